"""Training memory and step time: ``pomdp train`` on memory-mapped versions vs versions read into memory.

Two measurements on versions already in a store (collect them first, e.g.
``collect --env memory-s11 --expert dp --start left_room --episodes 2000 --seed 0 --workers 2`` and the
same with ``--episodes 150000 --seed 1``):

- Peak anonymous memory: ``pomdp train --policy P --dataset REF --eval-every 0`` runs as a child process;
  its ``RssAnon`` (``/proc/PID/status``: private memory, not the file pages a map brings in) is read every
  few milliseconds, and once the progress bar shows ``--steps`` steps the child is stopped with SIGTERM
  (its clean-stop path). Per version: ``mapped`` with no cache (the run builds it), ``mapped`` again (the
  cache verified and used), and ``memory``. Target: the large version's peak within 200 MB of the small
  one's (mapped, warm).
- Step time: in this process, both loaders on the large version, the same initial model, the same
  batches (same seed); ``train_step`` timed in CPU time in interleaved blocks, the median block counts.
  Target: mapped <= 1.2x memory. The page cache holds the mapped files here (warm): a version larger
  than RAM reads from disk, which this does not measure.

    python benchmarks/bench_train_memory.py --store DIR --small REF --large REF [--policy framestack]
        [--steps 40] [--write-results]
"""

import argparse
import copy
import json
import os
import re
import shutil
import signal
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import report_folder  # beside this script (run as python benchmarks/NAME.py)
import torch
from lerobot.policies.factory import get_policy_class

from policies.train.config import TrainConfig
from policies.train.data import build_policy_config, load_training_data, make_sampler, resolved_batch_size
from policies.train.loop import train_step
from pomdp_datasets.allocator import keep_freed_memory
from pomdp_datasets.mapped import cache_root, clear_cache
from pomdp_datasets.store import LocalStore

MEMORY_TARGET_MB = 200
STEP_TARGET = 1.2
PROGRESS = re.compile(rb"(\d+)/(\d+) \[")


def status(pid: int) -> dict[str, int]:
    """``RssAnon``, ``RssFile``, ``VmHWM`` of a process, in bytes (empty once it is gone)."""
    values = {}
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            key, _, rest = line.partition(":")
            if key in ("RssAnon", "RssFile", "VmHWM"):
                values[key] = int(rest.split()[0]) * 1024
    except (OSError, ValueError):
        return {}
    return values


def run_train(store: Path, ref: str, policy: str, loader: str, steps: int, out: Path) -> dict:
    """One ``pomdp train`` child, stopped after ``steps`` steps; its peak RssAnon and more."""
    pomdp = Path(sys.executable).parent / "pomdp"
    command = [
        str(pomdp),
        "train",
        "--policy",
        policy,
        "--dataset",
        ref,
        "--epochs",
        "1",
        "--eval-every",
        "0",
    ]
    command += ["--save-every", "0", "--loader", loader, "--store", str(store), "--out", str(out)]
    start = time.perf_counter()
    child = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    peak: dict[str, int] = {}
    last: dict[str, int] = {}
    done = threading.Event()

    def poll() -> None:
        while not done.is_set():
            now = status(child.pid)
            if now:
                last.update(now)
                for key, value in now.items():
                    peak[key] = max(peak.get(key, 0), value)
            time.sleep(0.002)

    poller = threading.Thread(target=poll, daemon=True)
    poller.start()
    seen, first_step = 0, None
    buffer = b""
    while True:
        chunk = child.stderr.read1(4096)
        if not chunk:
            break
        buffer = (buffer + chunk)[-4096:]
        found = PROGRESS.findall(buffer)
        if found:
            seen = int(found[-1][0])
            if seen >= 1 and first_step is None:
                first_step = time.perf_counter() - start
            if seen >= steps and child.poll() is None:
                child.send_signal(signal.SIGTERM)
    child.wait()
    done.set()
    poller.join()
    shutil.rmtree(out, ignore_errors=True)
    return {
        "loader": loader,
        "steps_seen": seen,
        "exit_code": child.returncode,
        "peak_rss_anon_mb": peak.get("RssAnon", 0) / 1e6,
        "peak_rss_file_mb": peak.get("RssFile", 0) / 1e6,
        "vm_hwm_mb": last.get("VmHWM", 0) / 1e6,
        "seconds_to_first_step": first_step,
        "seconds": time.perf_counter() - start,
    }


def memory_rows(store: Path, refs: dict[str, str], policy: str, steps: int) -> list[dict]:
    rows = []
    root = cache_root(store)
    with tempfile.TemporaryDirectory() as tmp:
        for size, ref in refs.items():
            manifest = LocalStore(store).manifest(ref)
            for loader, cache in (("mapped", "cold"), ("mapped", "warm"), ("memory", "-")):
                if cache == "cold":
                    clear_cache(root)
                row = run_train(store, ref, policy, loader, steps, Path(tmp) / "run")
                row.update(version=size, ref=manifest.ref, episodes=manifest.episodes, frames=manifest.frames)
                row["cache"] = cache
                rows.append(row)
                print(json.dumps(row), flush=True)
    return rows


def step_loops(store: Path, ref: str, policy: str, block: int) -> tuple[dict, dict]:
    """A timed block of ``train_step``s for each loader, from one initial model."""
    config = TrainConfig(policy=policy, dataset=ref, eval_every=0)
    loops, info = {}, {}
    torch.manual_seed(0)
    base = None
    for loader in ("mapped", "memory"):
        data = load_training_data(ref, LocalStore(store), "cpu", loader)
        policy_config = build_policy_config(config, data)
        if base is None:
            base = get_policy_class(config.policy_type)(policy_config).train()
        model = copy.deepcopy(base)
        optimizer = policy_config.get_optimizer_preset().build(model.get_optim_params())
        params = [p for p in model.parameters() if p.requires_grad]
        batch_size = resolved_batch_size(config, policy_config)
        batches = iter(make_sampler(policy_config, data, batch_size, 0))
        clip = policy_config.get_optimizer_preset().grad_clip_norm

        def loop(model=model, optimizer=optimizer, params=params, batches=batches, clip=clip) -> int:
            for _ in range(block):
                train_step(model, optimizer, next(batches), params, clip)
            return block

        loops[loader] = loop
        info = {"batch_size": batch_size, "frames": data.tensors.num_frames}
    return loops, info


def median_ms(loops: dict, repeats: int) -> dict[str, float]:
    names = list(loops)
    runs = {name: [] for name in names}
    for name in names:
        loops[name]()
    for repeat in range(repeats):
        for name in names[repeat % 2 :] + names[: repeat % 2]:
            start = time.process_time()
            steps = loops[name]()
            runs[name].append(1000 * (time.process_time() - start) / steps)
    return {name: statistics.median(values) for name, values in runs.items()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--store", required=True, help="the store holding both versions")
    parser.add_argument("--small", required=True, help="the small version, e.g. NAME@r1 (2,000 episodes)")
    parser.add_argument("--large", required=True, help="the large version, e.g. NAME@r2 (150,000 episodes)")
    parser.add_argument(
        "--policy", default="framestack", help="encoder of the memory runs (default framestack)"
    )
    parser.add_argument("--steps", type=int, default=40, help="training steps before each run is stopped")
    parser.add_argument("--step-policies", default="framestack,lstm", help="encoders of the step-time loops")
    parser.add_argument("--block", type=int, default=10, help="steps per timed block (default 10)")
    parser.add_argument("--repeats", type=int, default=7, help="interleaved blocks per loader (default 7)")
    parser.add_argument("--skip-memory", action="store_true", help="only the step times")
    report_folder.add_argument(parser)
    args = parser.parse_args()
    torch.set_num_threads(1)
    keep_freed_memory()  # as pomdp train runs (both loaders under it)
    store = Path(args.store)
    refs = {"small": args.small, "large": args.large}
    rows = [] if args.skip_memory else memory_rows(store, refs, args.policy, args.steps)
    steps = []
    for policy in args.step_policies.split(","):
        loops, info = step_loops(store, args.large, policy, args.block)
        ms = median_ms(loops, args.repeats)
        steps.append({"policy": policy, **info, **{f"{k}_ms": v for k, v in ms.items()}})
        steps[-1]["ratio"] = ms["mapped"] / ms["memory"]
        print(json.dumps(steps[-1]), flush=True)
    peak = {(r["version"], r["loader"], r["cache"]): r["peak_rss_anon_mb"] for r in rows}
    report = {
        "machine": f"{os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f} at the end",
        "policy": args.policy,
        "steps": args.steps,
        "memory_runs": rows,
        "memory_target_mb": MEMORY_TARGET_MB,
        "large_minus_small_mapped_warm_mb": peak.get(("large", "mapped", "warm"), 0)
        - peak.get(("small", "mapped", "warm"), 0),
        "large_minus_small_mapped_cold_mb": peak.get(("large", "mapped", "cold"), 0)
        - peak.get(("small", "mapped", "cold"), 0),
        "large_minus_small_memory_mb": peak.get(("large", "memory", "-"), 0)
        - peak.get(("small", "memory", "-"), 0),
        "step_time": {
            "clock": "process CPU time, median of interleaved blocks",
            "block": args.block,
            "repeats": args.repeats,
            "target": STEP_TARGET,
            "rows": steps,
        },
    }
    results = report_folder.folder(args)
    (results / "train_memory.json").write_text(json.dumps(report, indent=2) + "\n")
    (results / "train_memory.md").write_text("\n".join(markdown(report)) + "\n")
    print(json.dumps({k: v for k, v in report.items() if k.startswith("large_")}, indent=2))


def markdown(report: dict) -> list[str]:
    runs, step = report["memory_runs"], report["step_time"]
    lines = [
        f"# Training memory and step time, memory-mapped vs in memory ({report['machine']})",
        "",
        f"Peak anonymous memory (`RssAnon`, sampled every 2 ms) of `pomdp train --policy {report['policy']}"
        f" --eval-every 0`, stopped after {report['steps']} steps. Cold: no column cache (the run builds "
        "it); warm: the cache is there (verified, used).",
        "",
        "| version | episodes | frames | loader | cache | peak RssAnon MB | peak RssFile MB | s to step 1 |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in runs:
        first = r["seconds_to_first_step"]
        lines.append(
            f"| {r['ref']} | {r['episodes']:,} | {r['frames']:,} | {r['loader']} | {r['cache']} "
            f"| {r['peak_rss_anon_mb']:.0f} | {r['peak_rss_file_mb']:.0f} "
            f"| {'-' if first is None else f'{first:.1f}'} |"
        )
    lines += [
        "",
        f"Large minus small, peak RssAnon: mapped warm {report['large_minus_small_mapped_warm_mb']:+.0f} MB, "
        f"mapped cold {report['large_minus_small_mapped_cold_mb']:+.0f} MB, in memory "
        f"{report['large_minus_small_memory_mb']:+.0f} MB (target: mapped within "
        f"{report['memory_target_mb']} MB).",
        "",
        f"Step time on the large version: `train_step` on each loader's batches (same initial model, same "
        f"seed), {step['clock']}, {step['repeats']} blocks of {step['block']} steps.",
        "",
        "| encoder | batch | mapped ms/step | in memory ms/step | mapped / in memory | target |",
        "|---|---|---|---|---|---|",
    ]
    for r in step["rows"]:
        lines.append(
            f"| {r['policy']} | {r['batch_size']} | {r['mapped_ms']:.2f} | {r['memory_ms']:.2f} "
            f"| {r['ratio']:.3f}x | <= {step['target']}x |"
        )
    return lines


if __name__ == "__main__":
    main()
