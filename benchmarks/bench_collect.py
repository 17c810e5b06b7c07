"""Collection speed: DP-expert collection (planning and writing included) vs replaying its actions.

The baseline is the environment alone: for every collected episode, ``reset(seed)`` and the same actions,
in one process. Both run in this one process run, so the ratios hold on a noisy machine.
Targets: >= 0.8x the replay rate with one process, >= 1.7x it with ``--workers 2``.

``collect`` runs episodes in ``--workers`` processes and writes in the calling process, so ``--workers 1``
is one episode process with the writing beside it. The workers start from a fork server (this process
runs numpy's and pyarrow's threads: ``pomdp_datasets/processes.py``), whose children ``getrusage`` does not
count, so the CPU times are the calling process's: the writing, and the env itself for the replay. A
row runs the same episodes in the same two workers and drops them unwritten: what collection would reach
if writing were free. Another runs ``--workers 2`` with the writer as it was before per-episode quantiles
and data hashes, back to back with the writer as it is: their cost, judged by CPU (target >= 0.95x), as
wall-clock pairs vary by 20% and more here.

The number of episodes matters: a collection with workers starts a fork server (~1-3 s of imports here,
more on a busy machine), which 4,000 episodes (~26,000 frames on Memory S11 default) do not amortize;
20,000 do. ``--workers 1`` runs its episodes in the calling process, between the writes, and starts no
process; the row ``collect_1_pool`` runs it as it ran before, in a pool of one worker process, in the
same run, and both must give the same data hash.

    python benchmarks/bench_collect.py [--env memory-s11] [--start left_room] [--episodes 4000]
"""

import argparse
import contextlib
import json
import os
import resource
import tempfile
import time
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import report_folder  # beside this script (run as python benchmarks/NAME.py)

from collect import collector, episodes
from collect.collector import CollectRequest, collect, episode_chunks
from collect.envs import make_env
from pomdp_datasets import stats, v3_writer
from pomdp_datasets.store import LocalStore


def cpu_seconds() -> float:
    """CPU time of this process and its finished children: robust to other load on the machine."""
    me, children = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return me.ru_utime + me.ru_stime + children.ru_utime + children.ru_stime


def timed_collect(request: CollectRequest, store: LocalStore) -> tuple[float, float, int, str]:
    start, cpu = time.perf_counter(), cpu_seconds()
    manifest = collect(request, store, progress=False, command=["bench"])
    return time.perf_counter() - start, cpu_seconds() - cpu, manifest.frames, manifest.ref


class _NoDataHash:
    def __init__(self, features: dict) -> None:
        pass

    def update(self, columns: dict) -> None:
        pass

    def hexdigest(self, tasks: list[str]) -> str:
        return ""


@contextlib.contextmanager
def without_quantiles_and_data_hash():
    """The writer without per-episode quantiles in meta/episodes and without a data hash."""
    episode_stats, quantiles, hasher = stats.episode_stats, stats._episode_quantiles, v3_writer.DataHasher

    def without_quantiles(*args, **kwargs):
        return {k: v for k, v in episode_stats(*args, **kwargs).items() if k not in stats.QUANTILES}

    stats.episode_stats = without_quantiles
    stats._episode_quantiles = lambda rows, sizes, qs: np.zeros((len(qs), len(sizes), rows.shape[1]))
    v3_writer.DataHasher = _NoDataHash
    try:
        yield
    finally:
        stats.episode_stats, stats._episode_quantiles = episode_stats, quantiles
        v3_writer.DataHasher = hasher


@contextlib.contextmanager
def one_worker_in_a_pool():
    """``--workers 1`` as before: its episodes in a pool of one worker process, the writing here."""
    chunks = collector.episode_chunks

    @contextlib.contextmanager
    def in_a_pool(request, seeds):
        bounds = episodes.chunk_bounds(len(seeds), request.workers)
        with episodes.worker_pool_chunks(request, [seeds[first:end] for first, end in bounds]) as results:
            yield results

    collector.episode_chunks = in_a_pool
    try:
        yield
    finally:
        collector.episode_chunks = chunks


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
    report_folder.add_argument(parser)
    args = parser.parse_args()
    runs = ("replay", "collect_1", "collect_1_pool", "collect_2", "collect_2_before", "episodes_2")
    rates: dict[str, list[float]] = {run: [] for run in runs}
    cpu_per_frame: dict[str, list[float]] = {run: [] for run in runs}
    data_hashes: dict[str, set[str]] = {run: set() for run in runs}
    variants = {"collect_2_before": without_quantiles_and_data_hash, "collect_1_pool": one_worker_in_a_pool}
    with tempfile.TemporaryDirectory() as tmp:
        store = LocalStore(tmp)
        for repeat in range(args.repeats):
            # Each A/B pair runs back to back, in turns first.
            ones, twos = ("collect_1", "collect_1_pool"), ("collect_2", "collect_2_before")
            order = (*ones, *twos) if repeat % 2 == 0 else (*ones[::-1], *twos[::-1])
            for run in order:
                workers = 1 if run.startswith("collect_1") else 2
                request = CollectRequest(
                    env=args.env, start=args.start, episodes=args.episodes, seed=0, workers=workers
                )
                with variants[run]() if run in variants else contextlib.nullcontext():
                    seconds, cpu, frames, ref = timed_collect(request, store)
                rates[run].append(frames / seconds)
                cpu_per_frame[run].append(cpu / frames * 1e6)
                data_hashes[run].add(store.manifest(ref).data_hash)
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
        "ratio_1_worker_pool": best["collect_1_pool"] / best["replay"],
        # Wall clock: the median over the repeats of each back-to-back pair's ratio.
        "ratio_1_worker_here_vs_pool": float(
            np.median(np.array(rates["collect_1"]) / np.array(rates["collect_1_pool"]))
        ),
        "same_data_hash": len(set().union(*(data_hashes[run] for run in runs if run.startswith("collect_1"))))
        == 1
        and len(data_hashes["collect_1"] | data_hashes["collect_2"]) == 1,
        "data_hash": sorted(data_hashes["collect_1"]),
        "ratio_2_workers": best["collect_2"] / best["replay"],
        "ratio_2_workers_nothing_written": best["episodes_2"] / best["replay"],
        # Wall clock: the median over the repeats of each back-to-back pair's ratio (noisy here).
        "ratio_quantiles_and_data_hash": float(
            np.median(np.array(rates["collect_2"]) / np.array(rates["collect_2_before"]))
        ),
        # CPU: two busy cores share a frame's env steps (the replay's CPU, a lower bound of the workers'
        # cost: no planning) and its writing, so the rate moves as their sum does.
        "ratio_quantiles_and_data_hash_cpu": (cpu["replay"] + cpu["collect_2_before"])
        / (cpu["replay"] + cpu["collect_2"]),
        "targets": {"ratio_1_worker": 0.8, "ratio_2_workers": 1.7, "ratio_quantiles_and_data_hash_cpu": 0.95},
        "all_runs": rates,
    }
    results = report_folder.folder(args)
    (results / "collect.json").write_text(json.dumps(report, indent=2) + "\n")
    lines = [
        f"# Collection speed ({args.env}, start {args.start}, {args.episodes} episodes, "
        f"{manifest.mean_length:.2f} frames/episode, best of {args.repeats})",
        "",
        "| run | frames/s | vs replay | target |",
        "|---|---|---|---|",
        f"| env replay of the same actions (1 process) | {best['replay']:.0f} | 1.00x | |",
        f"| DP collection, --workers 1 (episodes in this process) | {best['collect_1']:.0f} | "
        f"{report['ratio_1_worker']:.2f}x | >= 0.8x |",
        f"| DP collection, --workers 1 as before (a pool of one, from a fork server) | "
        f"{best['collect_1_pool']:.0f} | {report['ratio_1_worker_pool']:.2f}x | |",
        f"| DP collection, --workers 2 | {best['collect_2']:.0f} | {report['ratio_2_workers']:.2f}x "
        "| >= 1.7x |",
        f"| DP episodes in 2 workers, nothing written | {best['episodes_2']:.0f} | "
        f"{report['ratio_2_workers_nothing_written']:.2f}x | |",
        f"| DP collection, --workers 2, without per-episode quantiles and data hash | "
        f"{best['collect_2_before']:.0f} | {best['collect_2_before'] / best['replay']:.2f}x | |",
        "",
        f"Per-episode quantiles and the data hash cost the writing process "
        f"{cpu['collect_2'] - cpu['collect_2_before']:.1f} us of CPU a frame ({cpu['collect_2']:.1f} us "
        f"against {cpu['collect_2_before']:.1f} us); with a frame's env steps ({cpu['replay']:.1f} us) on "
        f"the same two cores, collection runs at {report['ratio_quantiles_and_data_hash_cpu']:.3f}x the "
        "rate without them (target >= 0.95x). By the wall clock, the median of "
        f"{args.repeats} back-to-back pairs is {report['ratio_quantiles_and_data_hash']:.3f}x (pairs: "
        + ", ".join(
            f"{a / b:.2f}" for a, b in zip(rates["collect_2"], rates["collect_2_before"], strict=True)
        )
        + "; this machine's load moves single runs by 20% and more).",
    ]
    lines += [
        "",
        f"--workers 1 in this process against a pool of one: {report['ratio_1_worker_here_vs_pool']:.3f}x "
        "(median of the back-to-back pairs: "
        + ", ".join(f"{a / b:.2f}" for a, b in zip(rates["collect_1"], rates["collect_1_pool"], strict=True))
        + f"). Same data hash for every run of both and of --workers 2: {report['same_data_hash']} "
        f"({', '.join(report['data_hash'])}).",
    ]
    lines += [
        "",
        f"CPU time per frame of the calling process (the workers' is not counted): the env replay "
        f"{cpu['replay']:.1f} us; collection {cpu['collect_1']:.1f} us (--workers 1: its episodes too) and "
        f"{cpu['collect_2']:.1f} us (--workers 2), of which {cpu['collect_2'] - cpu['episodes_2']:.1f} us "
        "writing (the rest takes the workers' results). "
        f"Load average during the run: {', '.join(f'{x:.2f}' for x in os.getloadavg())}.",
    ]
    (results / "collect.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
