"""Where the held-out failures are: ``python results/memory-held-out/failures.py``.

For each run's ``eval-test.json`` in ``runs/``, re-creates each episode's layout from its reset seed and
groups the episodes by hallway end, start column and cue; prints the groups that have failures.
"""

import collections
import json
from pathlib import Path

from collect.envs import make_env

HERE = Path(__file__).resolve().parent


def groups(task: str, records: list[dict]) -> dict[tuple, list[int]]:
    env = make_env(task, "default")
    base = env.unwrapped
    by: dict[tuple, list[int]] = collections.defaultdict(lambda: [0, 0])
    for record in records:
        env.reset(seed=record["seed"])
        hallway_end = int(base.success_pos[0]) - 1  # the choice objects stand one column past its end
        cue = type(base.grid.get(1, base.height // 2 - 1)).__name__.lower()
        key = (hallway_end, int(base.agent_pos[0]), cue)
        by[key][0] += record["success"]
        by[key][1] += 1
    return by


def main() -> None:
    for path in sorted((HERE / "runs").glob("*/eval-test*.json")):
        result = json.loads(path.read_text())
        by = groups(result["task"], result["records"])
        failing = {k: v for k, v in sorted(by.items()) if v[0] < v[1]}
        cells = ", ".join(f"end {e} start x {x} cue {c}: {ok}/{n}" for (e, x, c), (ok, n) in failing.items())
        print(f"{path.parent.name}: {len(failing)} of {len(by)} (end, start, cue) groups fail: {cells}")


if __name__ == "__main__":
    main()
