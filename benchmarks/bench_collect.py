"""Collection speed: DP-expert collection (planning and writing included) vs replaying its actions.

The baseline is the environment alone: for every collected episode, ``reset(seed)`` and the same actions,
in one process. Both run in this one process run, so the ratios hold on a noisy machine.
Targets: >= 0.8x the replay rate with one process, >= 1.7x it with ``--workers 2``.

``collect`` runs episodes in ``--workers`` forked processes and writes in the calling process, so
``--workers 1`` is one episode process with the writing beside it; the CPU time per frame (all processes)
says what that costs in total. A last row runs the same episodes in the same two workers and drops them
unwritten: what collection would reach if writing were free.

    python benchmarks/bench_collect.py [--env memory-s11] [--start left_room] [--episodes 4000]
"""

import argparse
import json
import os
import resource
import tempfile
import time
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq

from collect.collector import CollectRequest, collect, episode_chunks
from collect.envs import make_env
from pomdp_datasets.store import LocalStore

RESULTS = Path(__file__).parent / "results"


def cpu_seconds() -> float:
    """CPU time of this process and its finished children: robust to other load on the machine."""
    me, children = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return me.ru_utime + me.ru_stime + children.ru_utime + children.ru_stime


def timed_collect(request: CollectRequest, store: LocalStore) -> tuple[float, float, int, str]:
    start, cpu = time.perf_counter(), cpu_seconds()
    manifest = collect(request, store, progress=False, command=["bench"])
    return time.perf_counter() - start, cpu_seconds() - cpu, manifest.frames, manifest.ref


def timed_episodes(request: CollectRequest) -> tuple[float, float, int]:
    """The collection's episodes alone: the same worker processes, every batch dropped unwritten."""
    start, cpu, frames = time.perf_counter(), cpu_seconds(), 0
    with episode_chunks(request, request.seeds()) as chunks:
        for chunk in chunks:
            frames += chunk.frames
    return time.perf_counter() - start, cpu_seconds() - cpu, frames


def replay(
    env_name: str, start_name: str, seeds: list[int], actions: list[np.ndarray]
) -> tuple[float, float, int]:
    env = make_env(env_name, start_name)
    frames = 0
    begin, cpu = time.perf_counter(), cpu_seconds()
    for seed, episode_actions in zip(seeds, actions, strict=True):
        env.reset(seed=seed)
        for action in episode_actions:
            env.step(int(action))
        frames += len(episode_actions)
    return time.perf_counter() - begin, cpu_seconds() - cpu, frames


def episode_actions(root: Path) -> list[np.ndarray]:
    table = pq.read_table(sorted((root / "data").rglob("*.parquet"))[0], columns=["episode_index", "action"])
    index = table.column("episode_index").to_numpy()
    action = table.column("action").to_numpy()
    bounds = np.flatnonzero(np.diff(index)) + 1
    return np.split(action, bounds)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="memory-s11")
    parser.add_argument("--start", default="left_room")
    parser.add_argument("--episodes", type=int, default=4000)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    runs = ("replay", "collect_1", "collect_2", "episodes_2")
    rates: dict[str, list[float]] = {run: [] for run in runs}
    cpu_per_frame: dict[str, list[float]] = {run: [] for run in runs}
    with tempfile.TemporaryDirectory() as tmp:
        store = LocalStore(tmp)
        for _ in range(args.repeats):
            for workers in (1, 2):
                request = CollectRequest(
                    env=args.env, start=args.start, episodes=args.episodes, seed=0, workers=workers
                )
                seconds, cpu, frames, ref = timed_collect(request, store)
                rates[f"collect_{workers}"].append(frames / seconds)
                cpu_per_frame[f"collect_{workers}"].append(cpu / frames * 1e6)
            seconds, cpu, frames = timed_episodes(request)
            rates["episodes_2"].append(frames / seconds)
            cpu_per_frame["episodes_2"].append(cpu / frames * 1e6)
            manifest = store.manifest(ref)
            seconds, cpu, frames = replay(
                args.env, args.start, manifest.episode_seeds, episode_actions(store.path(ref))
            )
            rates["replay"].append(frames / seconds)
            cpu_per_frame["replay"].append(cpu / frames * 1e6)
    best = {key: max(values) for key, values in rates.items()}
    cpu = {key: min(values) for key, values in cpu_per_frame.items()}
    report = {
        "env": args.env,
        "start": args.start,
        "episodes": args.episodes,
        "frames_per_episode": manifest.mean_length,
        "frames_per_second": best,
        "cpu_us_per_frame": cpu,
        "load_average": os.getloadavg(),
        "ratio_1_worker": best["collect_1"] / best["replay"],
        "ratio_2_workers": best["collect_2"] / best["replay"],
        "ratio_2_workers_nothing_written": best["episodes_2"] / best["replay"],
        # What two fully busy cores could give at the measured CPU cost of a collected frame.
        "cpu_bound_2_workers": 2 * cpu["replay"] / cpu["collect_2"],
        "targets": {"ratio_1_worker": 0.8, "ratio_2_workers": 1.7},
        "all_runs": rates,
    }
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / "collect.json").write_text(json.dumps(report, indent=2) + "\n")
    lines = [
        f"# Collection speed ({args.env}, start {args.start}, {args.episodes} episodes, "
        f"{manifest.mean_length:.2f} frames/episode, best of {args.repeats})",
        "",
        "| run | frames/s | vs replay | target |",
        "|---|---|---|---|",
        f"| env replay of the same actions (1 process) | {best['replay']:.0f} | 1.00x | |",
        f"| DP collection, --workers 1 | {best['collect_1']:.0f} | {report['ratio_1_worker']:.2f}x "
        "| >= 0.8x |",
        f"| DP collection, --workers 2 | {best['collect_2']:.0f} | {report['ratio_2_workers']:.2f}x "
        "| >= 1.7x |",
        f"| DP episodes in 2 workers, nothing written | {best['episodes_2']:.0f} | "
        f"{report['ratio_2_workers_nothing_written']:.2f}x | |",
    ]
    lines += [
        "",
        f"CPU time per frame (all processes): replay {cpu['replay']:.1f} us, collection "
        f"{cpu['collect_1']:.1f} us (--workers 1), {cpu['collect_2']:.1f} us (--workers 2), of which "
        f"{cpu['collect_2'] - cpu['episodes_2']:.1f} us writing. With two cores "
        f"fully busy at that cost, 2 workers could reach at most {report['cpu_bound_2_workers']:.2f}x the "
        "replay rate. "
        f"Load average during the run: {', '.join(f'{x:.2f}' for x in os.getloadavg())}.",
    ]
    (RESULTS / "collect.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
