"""How often each round's expert never showed the cue: ``python results/memory-held-out/looks.py``.

For every LSTM A2D run kept in the folders of ``runs.py`` whose store ``run_a2d.sh`` left under
``outputs/``, replays each round's version (its reset seeds and stored actions, :mod:`eval.replay`) and
counts the episodes in which the cue was never in the agent's view, by hallway end. The go expert acts on
the cue: such an episode shows a turn that no learner that has not seen the cue can imitate. Writes
``looks.txt`` beside this file, keeping the counts it held for runs whose stores are not here.
"""

import collections
import json
from pathlib import Path

from failures import group  # this folder's scripts (run as a script, its folder is on the path)
from runs import A2D_RUNS

from collect.envs import make_env
from eval.cue_window import task_cue_cell
from eval.replay import replay_episodes
from pomdp_datasets.loader import EpisodeTensors
from pomdp_datasets.store import LocalStore

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent.parent
COUNTED = " (cue never in view): "  # between a run's name and its counts in looks.txt


def unseen_by_end(store: LocalStore, ref: str) -> tuple[int, int, dict[int, int]]:
    """Episodes of ``ref``, those whose cue was never in view, and those per hallway end."""
    manifest = store.manifest(ref)
    tensors = EpisodeTensors.from_folder(store.path(ref))
    cue = task_cue_cell(manifest)
    env = make_env(manifest.env, manifest.start)
    by_end: dict[int, int] = collections.Counter()
    replays = replay_episodes(manifest, tensors, [cue])
    for seed, replay in zip(manifest.episode_seeds, replays, strict=True):
        if not replay.visible.any():
            env.reset(seed=seed)
            by_end[group(env.unwrapped)[0]] += 1
    return len(replays), sum(by_end.values()), dict(sorted(by_end.items()))


def earlier_counts(path: Path) -> dict[str, str]:
    """The counts ``path`` (an earlier ``looks.txt``) holds, by run (``folder/run``)."""
    if not path.is_file():
        return {}
    lines = path.read_text().splitlines()
    return {line.split(COUNTED)[0]: line for line in lines if COUNTED in line}


def main() -> None:
    lines, earlier = [], earlier_counts(HERE / "looks.txt")
    for runs, outputs in A2D_RUNS.items():
        for folder in sorted(p for p in (HERE / runs).glob("*-lstm-s*") if (p / "rounds.jsonl").is_file()):
            config = json.loads((folder / "config.json").read_text())
            store_path = ROOT / outputs / f"store-{config['env']}"
            if not store_path.is_dir():
                missing = f"{runs}/{folder.name}: its store {store_path.relative_to(ROOT)} is not here"
                lines.append(earlier.get(f"{runs}/{folder.name}", missing))
                continue
            store = LocalStore(store_path)
            rounds = [json.loads(line) for line in (folder / "rounds.jsonl").read_text().splitlines()]
            counts = []
            for record in rounds:
                episodes, unseen, by_end = unseen_by_end(store, record["dataset"])
                ends = ", ".join(f"end {end}: {n}" for end, n in by_end.items())
                counts.append(f"round {record['round']} {unseen}/{episodes}" + (f" ({ends})" if ends else ""))
            lines.append(f"{runs}/{folder.name}{COUNTED}" + "; ".join(counts))
    (HERE / "looks.txt").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
