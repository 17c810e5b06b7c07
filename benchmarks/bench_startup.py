"""Training start-up: what ``pomdp train`` does before its first step with the data, timed in one process.

``load_training_data`` resolves a stored version, checks it (links, every file's sha256, the manifest's
fields, the data hash of the decoded columns) and loads it into tensors. Each of ``--repeats`` runs is
timed on its own (wall and CPU seconds) and the medians are printed, as one JSON object on stdout;
nothing is written unless ``--out`` names a file. To compare two checkouts, run this script with each
one first on ``PYTHONPATH``, on the same store and version (it only uses ``load_training_data``)::

    python benchmarks/bench_startup.py --store STORE --ref NAME@rN [--repeats 7]
    PYTHONPATH=/path/to/other/checkout python benchmarks/bench_startup.py --store STORE --ref NAME@rN
"""

import argparse
import json
import statistics
import time
from pathlib import Path

import torch

import pomdp_datasets
from policies.train.data import load_training_data
from pomdp_datasets.store import LocalStore


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--store", required=True, help="the store holding the version")
    parser.add_argument("--ref", required=True, help="the version, NAME@rN")
    parser.add_argument("--repeats", type=int, default=7, help="timed runs (default 7); the median counts")
    parser.add_argument("--out", default=None, help="also write the JSON report to this file")
    args = parser.parse_args()
    torch.set_num_threads(1)
    store = LocalStore(args.store)
    load_training_data(args.ref, store)  # warm-up: imports, page cache
    seconds, cpu = [], []
    for _ in range(args.repeats):
        start, start_cpu = time.perf_counter(), time.process_time()
        data = load_training_data(args.ref, store)
        seconds.append(time.perf_counter() - start)
        cpu.append(time.process_time() - start_cpu)
    report = {
        "code": str(Path(pomdp_datasets.__file__).parent.parent),
        "ref": data.manifest.ref,
        "frames": data.tensors.num_frames,
        "median_s": round(statistics.median(seconds), 4),
        "min_s": round(min(seconds), 4),
        "max_s": round(max(seconds), 4),
        "median_cpu_s": round(statistics.median(cpu), 4),  # every thread's: less moved by a busy machine
    }
    print(json.dumps(report))
    if args.out:
        Path(args.out).write_text(json.dumps(report, indent=2) + "\n")


if __name__ == "__main__":
    main()
