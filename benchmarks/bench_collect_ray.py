"""Collection on Ray vs local workers: ``collect --ray --workers N`` (a local Ray of N CPUs, started and
stopped by each collection) against ``collect --workers N``, on the same request, in the same run.

Both write in the calling process and give the same bytes (the data hash is checked for every run).
The pairs run back to back, in turns first; the report keeps the best rate of each and the median of the
pairs' ratios (target: ``--ray`` >= 0.9x ``--workers N``). Ray's own start and stop (``ray.init`` /
``ray.shutdown`` of a local Ray, no work) is timed apart, so the rate once Ray runs can be read off too.
It also reports what a collection costs to store: bytes on disk per episode and per frame.

    python benchmarks/bench_collect_ray.py [--env memory-s11] [--start default] [--episodes 20000]
"""

import argparse
import json
import os
import tempfile
import time

import numpy as np
import report_folder  # beside this script (run as python benchmarks/NAME.py)

from collect.collector import CollectRequest, collect
from pomdp_datasets.ray_session import LOCAL, ray_session
from pomdp_datasets.store import LocalStore


def timed_collect(request: CollectRequest, store: LocalStore) -> tuple[float, int, str, str]:
    start = time.perf_counter()
    manifest = collect(request, store, progress=False, command=["bench"])
    return time.perf_counter() - start, manifest.frames, manifest.data_hash, manifest.ref


def ray_start_stop(workers: int) -> float:
    start = time.perf_counter()
    with ray_session(LOCAL, workers):
        pass
    return time.perf_counter() - start


def folder_bytes(root) -> int:
    return sum(path.stat().st_size for path in root.rglob("*") if path.is_file())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="memory-s11")
    parser.add_argument("--start", default="default")
    parser.add_argument("--episodes", type=int, default=20000)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--repeats", type=int, default=3)
    report_folder.add_argument(parser)
    args = parser.parse_args()
    runs = ("local", "ray")
    rates: dict[str, list[float]] = {run: [] for run in runs}
    seconds: dict[str, list[float]] = {run: [] for run in runs}
    data_hashes: set[str] = set()
    with tempfile.TemporaryDirectory() as tmp:
        store = LocalStore(tmp)
        for repeat in range(args.repeats):
            for run in runs if repeat % 2 == 0 else runs[::-1]:
                # A name per run, so that no run reuses another's version: each one writes.
                request = CollectRequest(
                    env=args.env,
                    start=args.start,
                    episodes=args.episodes,
                    seed=0,
                    workers=args.workers,
                    name=f"bench-{run}-{repeat}",
                    ray=LOCAL if run == "ray" else None,
                )
                took, frames, data_hash, ref = timed_collect(request, store)
                rates[run].append(frames / took)
                seconds[run].append(took)
                data_hashes.add(data_hash)
        manifest = store.manifest(ref)
        stored = folder_bytes(store.path(ref))
    start_stop = [ray_start_stop(args.workers) for _ in range(2)]
    best = {run: max(values) for run, values in rates.items()}
    pairs = np.array(rates["ray"]) / np.array(rates["local"])
    # The rate --ray would have once its Ray runs: its best time less Ray's least start-and-stop time.
    ray_running = manifest.frames / (min(seconds["ray"]) - min(start_stop))
    report = {
        "env": args.env,
        "start": args.start,
        "episodes": args.episodes,
        "workers": args.workers,
        "frames_per_episode": manifest.mean_length,
        "frames_per_second": best,
        "ratio_ray_vs_workers": best["ray"] / best["local"],
        "ratio_ray_vs_workers_median_pair": float(np.median(pairs)),
        "ray_start_stop_seconds": min(start_stop),
        "ratio_ray_running_vs_workers": ray_running / best["local"],
        "frames_per_second_per_worker": best["local"] / args.workers,
        "episodes_per_second_per_worker": best["local"] / args.workers / manifest.mean_length,
        "bytes_per_episode": stored / manifest.episodes,
        "bytes_per_frame": stored / manifest.frames,
        "same_data_hash": len(data_hashes) == 1,
        "data_hash": sorted(data_hashes),
        "load_average": os.getloadavg(),
        "targets": {"ratio_ray_vs_workers": 0.9},
        "all_runs": rates,
        "all_seconds": seconds,
    }
    results = report_folder.folder(args)
    (results / "collect_ray.json").write_text(json.dumps(report, indent=2) + "\n")
    lines = [
        f"# Collection on a local Ray vs local workers ({args.env}, start {args.start}, "
        f"{args.episodes} episodes, {manifest.mean_length:.2f} frames/episode, {args.workers} workers, "
        f"best of {args.repeats})",
        "",
        "| run | frames/s | vs --workers | target |",
        "|---|---|---|---|",
        f"| collect --workers {args.workers} | {best['local']:.0f} | 1.00x | |",
        f"| collect --ray --workers {args.workers} (a local Ray, started and stopped by the run) | "
        f"{best['ray']:.0f} | {report['ratio_ray_vs_workers']:.2f}x | >= 0.9x |",
        f"| the same, less Ray's start and stop ({min(start_stop):.1f} s) | {ray_running:.0f} | "
        f"{report['ratio_ray_running_vs_workers']:.2f}x | |",
        "",
        "Pairs (--ray / --workers, back to back): " + ", ".join(f"{r:.2f}" for r in pairs) + f"; median "
        f"{report['ratio_ray_vs_workers_median_pair']:.2f}x. Same data hash for every run: "
        f"{report['same_data_hash']} ({', '.join(report['data_hash'])}). Stored: "
        f"{report['bytes_per_episode']:.0f} bytes per episode ({report['bytes_per_frame']:.0f} per frame). "
        f"Load average during the run: {', '.join(f'{x:.2f}' for x in os.getloadavg())}.",
    ]
    (results / "collect_ray.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
