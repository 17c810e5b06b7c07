"""Where the held-out failures are: ``python results/memory-held-out/failures.py``.

For each run's ``eval-test.json`` in the A2D runs' folders (``runs.py``) and ``runs-fixed-data/``,
re-creates each episode's layout from its reset seed and groups the episodes by hallway end, start column
and cue; prints the groups that have failures. Then, per task, the (end, start, cue) groups that have no
train layout at all, and how many (end, start) contexts hold 4, 3, 2, 1 or 0 train layouts of their 4
(each layout reached by seeded resets, checked against the enumerated count).
"""

import collections
import json
from pathlib import Path

from runs import A2D_RUNS  # this folder's module (run as a script, its folder is on the path)

from collect.envs import make_env
from collect.envs.layouts import initial_state, task_layouts
from pomdp_datasets.layouts import layout_id, layout_split

HERE = Path(__file__).resolve().parent
RUNS = (*A2D_RUNS, "runs-fixed-data")


def group(base) -> tuple[int, int, str]:
    """(hallway end, start column, cue) of the env's current layout."""
    hallway_end = int(base.success_pos[0]) - 1  # the choice objects stand one column past its end
    cue = type(base.grid.get(1, base.height // 2 - 1)).__name__.lower()
    return hallway_end, int(base.agent_pos[0]), cue


def upper_object(base) -> str:
    """The upper choice object of the env's current layout (``key`` or ``ball``)."""
    return type(base.grid.get(int(base.success_pos[0]), base.height // 2 - 2)).__name__.lower()


def groups(task: str, records: list[dict]) -> dict[tuple, list[int]]:
    env = make_env(task, "default")
    by: dict[tuple, list[int]] = collections.defaultdict(lambda: [0, 0])
    for record in records:
        env.reset(seed=record["seed"])
        key = group(env.unwrapped)
        by[key][0] += record["success"]
        by[key][1] += 1
    return by


def layouts(task: str, seeds: int = 20_000) -> dict[tuple, tuple[int, str]]:
    """Every layout of the task from the default start, keyed (hallway end, start column, cue, upper choice
    object): its first reset seed and its layout id; reached by seeded resets, checked against the
    enumerated layouts."""
    env = make_env(task, "default")
    found: dict[tuple, tuple[int, str]] = {}
    seen: set[str] = set()
    for seed in range(seeds):
        env.reset(seed=seed)
        base = env.unwrapped
        layout = layout_id(initial_state(base))
        seen.add(layout)
        found.setdefault((*group(base), upper_object(base)), (seed, layout))
    assert seen == task_layouts(task, "default"), "the seeds did not reach every layout"
    assert len(found) == len(seen), "two layouts have the same (end, start, cue, upper)"
    return found


def layout_splits(task: str, seeds: int = 20_000) -> dict[tuple, str]:
    """The split of every layout, keyed as :func:`layouts`."""
    return {key: layout_split(layout) for key, (_, layout) in layouts(task, seeds).items()}


def groups_without_train_layouts(splits: dict[tuple, str]) -> list[tuple]:
    sides: dict[tuple, set[str]] = collections.defaultdict(set)
    for (end, start, cue, _), split in splits.items():
        sides[end, start, cue].add(split)
    return sorted(key for key, seen in sides.items() if seen == {"test"})


def contexts_by_train_layouts(splits: dict[tuple, str]) -> dict[int, int]:
    """How many (hallway end, start column) contexts hold 4, 3, 2, 1 or 0 train layouts of their 4."""
    train: collections.Counter = collections.Counter()
    for (end, start, _, _), split in splits.items():
        train[end, start] += split == "train"
    return dict(sorted(collections.Counter(train.values()).items(), reverse=True))


def main() -> None:
    for path in sorted(p for runs in RUNS for p in (HERE / runs).glob("*/eval-test*.json")):
        result = json.loads(path.read_text())
        by = groups(result["task"], result["records"])
        failing = {k: v for k, v in sorted(by.items()) if v[0] < v[1]}
        cells = ", ".join(f"end {e} start x {x} cue {c}: {ok}/{n}" for (e, x, c), (ok, n) in failing.items())
        run = f"{path.parent.parent.name}/{path.parent.name}"
        print(f"{run}: {len(failing)} of {len(by)} (end, start, cue) groups fail: {cells}")
    for task in ("memory-s13-random", "memory-s17-random"):
        splits = layout_splits(task)
        print(
            f"{task}: (end, start, cue) groups with no train layout: {groups_without_train_layouts(splits)}"
        )
        print(f"{task}: (end, start) contexts by train layouts of 4: {contexts_by_train_layouts(splits)}")


if __name__ == "__main__":
    main()
