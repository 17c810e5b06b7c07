"""Resuming a killed collection: what a kill at 80% costs with ``collect --resume`` and without it.

A ``collect`` process (Memory S7 from ``default``, DP expert: the fastest task) is SIGKILLed once 80% of
its episodes are durable. From two copies of what it left, ``collect --resume`` finishes the collection
and ``collect`` without ``--resume`` starts it over. The second is an uninterrupted run from the first
episode, so the two content hashes must be equal; both run here, one after the other.

The issue's case is 500,000 episodes. A full run of that size takes far longer here than a benchmark
should (this box runs Memory S7 at a few hundred episodes a second), so the default is 50,000 episodes
and the report adds an extrapolation to ``--target`` episodes, labelled as one: the resume's start-up
(checking and reading back the durable files) grows with the durable episodes, the rest with the episodes
run, both at the rates measured here. ``--episodes 500000`` measures the real thing.

A last part measures what making every batch durable costs an uninterrupted collection: the writer alone
(no episodes) writing the collected episodes again, with and without its journal.

    python benchmarks/bench_resume.py [--episodes 50000] [--workers 2] [--kill-at 0.8] [--target 500000]
"""

import argparse
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import report_folder  # beside this script (run as python benchmarks/NAME.py)

from pomdp_datasets import schema
from pomdp_datasets.episode import EpisodeBatch
from pomdp_datasets.store import STAGING, LocalStore
from pomdp_datasets.v3_reader import read_episodes
from pomdp_datasets.v3_writer import WRITE_BATCH_EPISODES, V3Writer
from pomdp_datasets.write_journal import JOURNAL_FILE, durable_episodes


class Run:
    """A ``collect`` subprocess whose stderr lines are timestamped as they come."""

    def __init__(self, args: argparse.Namespace, store: Path, *extra: str):
        command = [
            sys.executable,
            "-m",
            "collect.cli",
            "--env",
            "memory-s7",
            "--episodes",
            str(args.episodes),
        ]
        command += ["--seed", "0", "--name", "bench", "--workers", str(args.workers), "--quiet"]
        self.start = time.perf_counter()
        self.process = subprocess.Popen(
            [*command, "--store", str(store), *extra],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            env={**os.environ, "OMP_NUM_THREADS": "1"},
        )
        self.lines: list[tuple[float, str]] = []
        self._reader = threading.Thread(target=self._read_stderr, daemon=True)
        self._reader.start()

    def _read_stderr(self) -> None:
        for line in self.process.stderr:
            self.lines.append((time.perf_counter() - self.start, line.rstrip()))

    def finish(self) -> dict:
        out = self.process.stdout.read()  # not communicate(): the reader thread owns stderr
        self.process.wait()
        seconds = time.perf_counter() - self.start
        self._reader.join()
        if self.process.returncode != 0:
            raise SystemExit(f"collect failed: {self.lines}")
        resumed = [(t, line) for t, line in self.lines if "resumed at episode" in line]
        return {
            "seconds": seconds,
            "ref": out.strip().splitlines()[-1],
            # Until the resumed run has checked and read back what it keeps (interpreter start included).
            "start_up_seconds": resumed[0][0] if resumed else None,
            "resumed_at": int(resumed[0][1].split("resumed at episode ")[1].split()[0]) if resumed else 0,
        }


def journal_of(store: Path) -> Path | None:
    found = sorted((store / STAGING).glob("resume-*/journal")) if (store / STAGING).is_dir() else []
    return found[0] if found else None


def kill_when_durable(run: Run, store: Path, episodes: int) -> tuple[float, int]:
    """SIGKILL ``run`` once ``episodes`` are durable: (seconds it ran, episodes durable)."""
    while True:
        if run.process.poll() is not None:
            raise SystemExit(f"collect ended before the kill: {run.lines}")
        journal = journal_of(store)
        if journal is not None and durable_episodes(journal) >= episodes:
            break
        time.sleep(0.05)
    run.process.send_signal(signal.SIGKILL)
    run.process.wait()
    return time.perf_counter() - run.start, durable_episodes(journal_of(store))


def write_with_writer(episodes: list, count: int, root: Path, journal: Path | None, finish: bool = True):
    """The writer alone on ``count`` episodes (``episodes`` cycled), in the collector's chunks of 64:
    (wall seconds, CPU seconds, frames)."""
    wall, cpu, frames = time.perf_counter(), time.process_time(), 0
    writer = V3Writer(root, schema.episode_features(7, 7), robot_type="minigrid", journal_dir=journal)
    for first in range(0, count, 64):
        chunk = [episodes[i % len(episodes)] for i in range(first, min(first + 64, count))]
        writer.add(EpisodeBatch.from_episodes(chunk))
        frames += sum(len(episode) for episode in chunk)
    if finish:
        writer.finalize()
    return time.perf_counter() - wall, time.process_time() - cpu, frames


def journal_cost(episodes: list, tmp: Path, repeats: int = 3) -> dict:
    """What making every batch durable costs the writer: the same episodes with and without a journal."""
    count = min(20000, len(episodes))
    runs: dict[str, list] = {"plain": [], "journaled": []}
    for repeat in range(repeats):
        runs["plain"].append(write_with_writer(episodes, count, tmp / f"plain-{repeat}", None))
        journal = tmp / f"journal-{repeat}"
        runs["journaled"].append(write_with_writer(episodes, count, tmp / f"journaled-{repeat}", journal))
    frames = runs["plain"][0][2]
    result = {"episodes": count}
    for name, measured in runs.items():
        result[f"wall_us_per_frame_{name}"] = min(m[0] for m in measured) / frames * 1e6
        result[f"cpu_us_per_frame_{name}"] = min(m[1] for m in measured) / frames * 1e6
    return result


def take_over_seconds(dataset: Path, journal: Path) -> float:
    """The writer taking over a killed run's staging: checking, reading back, replaying."""
    start = time.perf_counter()
    V3Writer(dataset, schema.episode_features(7, 7), robot_type="minigrid", journal_dir=journal)
    return time.perf_counter() - start


def take_over_at_scale(episodes: list, durable: int, tmp: Path) -> dict:
    """The take-over of ``durable`` episodes, measured: the writer alone writes that many (the collected
    episodes, cycled) with its journal and is dropped unfinished, as a kill would leave it."""
    write_with_writer(episodes, durable, tmp / "scale" / "dataset", tmp / "scale" / "journal", finish=False)
    complete = len(json.loads((tmp / "scale" / "journal" / JOURNAL_FILE).read_text())["completed"])
    seconds = take_over_seconds(tmp / "scale" / "dataset", tmp / "scale" / "journal")
    return {"durable": durable, "complete_data_files": complete, "seconds": seconds}


def extrapolate(report: dict, target: int) -> dict:
    """The same kill at ``target`` episodes: starting over at the rerun's time per episode; resuming is
    the measured take-over at that scale, the episodes left at the same time per episode, and the rest of
    what the resumed run took here (interpreter, pool start, finalize, publish: kept as measured)."""
    n, durable = report["episodes"], report["durable_at_kill"]
    per_episode = report["rerun"]["seconds"] / n
    fixed = report["resumed"]["seconds"] - report["take_over_seconds"] - per_episode * (n - durable)
    at_scale = report["take_over_at_target"]
    resume = max(fixed, 0.0) + at_scale["seconds"] + per_episode * (target - at_scale["durable"])
    rerun = per_episode * target
    return {"episodes": target, "rerun_seconds": rerun, "resume_seconds": resume, "ratio": rerun / resume}


def kill_and_finish(args: argparse.Namespace, tmp: Path) -> dict:
    """Kill a collection at ``kill_at``, then finish it with ``--resume`` and, from a copy, without."""
    resumed_store, rerun_store = tmp / "resumed", tmp / "rerun"
    killed = Run(args, resumed_store)
    killed_seconds, durable = kill_when_durable(killed, resumed_store, int(args.episodes * args.kill_at))
    staged = journal_of(resumed_store).parent
    staged_bytes = sum(p.stat().st_size for p in staged.rglob("*") if p.is_file())
    shutil.copytree(resumed_store, rerun_store)
    shutil.copytree(staged, tmp / "take-over")
    take_over = take_over_seconds(tmp / "take-over" / "dataset", tmp / "take-over" / "journal")
    resumed = Run(args, resumed_store, "--resume").finish()
    rerun = Run(args, rerun_store).finish()
    hashes = [
        LocalStore(s).manifest(r["ref"]).content_hash
        for s, r in ((resumed_store, resumed), (rerun_store, rerun))
    ]
    if hashes[0] != hashes[1]:
        raise SystemExit(f"content hashes differ: {hashes}")
    return {
        "killed_after_seconds": killed_seconds,
        "durable_at_kill": durable,
        "staged_mb_at_kill": staged_bytes / 1e6,
        "take_over_seconds": take_over,
        "resumed": resumed,
        "rerun": rerun,
        "content_hash": hashes[0],
        "hashes_equal": True,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=50000)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--kill-at", type=float, default=0.8)
    parser.add_argument("--target", type=int, default=500000)
    report_folder.add_argument(parser)
    args = parser.parse_args()
    report = {"env": "memory-s7", "start": "default", "expert": "dp", "episodes": args.episodes}
    report |= {"workers": args.workers, "kill_at": args.kill_at}
    with tempfile.TemporaryDirectory() as tmp:
        report |= kill_and_finish(args, Path(tmp))
        store = LocalStore(Path(tmp) / "rerun")
        manifest = store.manifest(report["rerun"]["ref"])
        report["frames_per_episode"] = manifest.mean_length
        episodes = read_episodes(store.path(manifest.ref), manifest.episode_seeds)
        report["journal_cost"] = journal_cost(episodes, Path(tmp) / "writer")
        if args.episodes != args.target:
            durable = int(args.target * report["durable_at_kill"] / args.episodes)
            report["take_over_at_target"] = take_over_at_scale(episodes, durable, Path(tmp))
            report["extrapolated"] = extrapolate(report, args.target)
    report["load_average"] = os.getloadavg()
    results = report_folder.folder(args)
    (results / "resume.json").write_text(json.dumps(report, indent=2) + "\n")
    (results / "resume.md").write_text(markdown(report))
    print(markdown(report))


def markdown(report: dict) -> str:
    n, durable = report["episodes"], report["durable_at_kill"]
    resumed, rerun, cost = report["resumed"], report["rerun"], report["journal_cost"]
    lines = [
        f"# Resuming a killed collection ({report['env']} {report['start']}, {report['expert']} expert, "
        f"{n:,} episodes, --workers {report['workers']})",
        "",
        f"`collect` was SIGKILLed after {report['killed_after_seconds']:.0f} s, with {durable:,} episodes "
        f"({durable / n:.0%}) durable in staging ({report['staged_mb_at_kill']:.0f} MB). Then, from "
        "copies of that store, one after the other:",
        "",
        "| finishing the collection | episodes run | wall time | vs starting over |",
        "|---|---|---|---|",
        f"| `collect --resume` | {n - resumed['resumed_at']:,} "
        f"(resumed at episode {resumed['resumed_at']:,}) "
        f"| {resumed['seconds']:.1f} s (until it runs episodes: {resumed['start_up_seconds']:.1f} s) "
        f"| {resumed['seconds'] / rerun['seconds']:.2f}x |",
        f"| `collect` (starts over) | {n:,} | {rerun['seconds']:.1f} s | 1.00x |",
        "",
        f"Content hashes equal: {report['content_hash'][:23]}... (the rerun is an uninterrupted run). "
        f"The resume used every durable batch: it ran again only what the killed run had not written yet "
        f"(less than one batch of {WRITE_BATCH_EPISODES} episodes, plus those in flight in the workers). "
        "Its time includes its start (interpreter, imports) and the writer's take-over of the staging: "
        "checking the sha256 of each complete data file, reading them back for the dataset statistics, "
        f"writing the open file's durable batches again: {report['take_over_seconds']:.2f} s for "
        f"{durable:,} episodes, measured alone on a copy.",
        "",
    ]
    if "extrapolated" in report:
        ex, scale = report["extrapolated"], report["take_over_at_target"]
        lines += [
            f"**Extrapolated to {ex['episodes']:,} episodes, partly measured**: the writer's take-over of "
            f"{scale['durable']:,} durable episodes ({scale['complete_data_files']} complete data "
            "file(s) and the open file's batches; the collected episodes written again, cycled) measured "
            f"here: {scale['seconds']:.1f} s. The episodes are not run: at the rerun's time per episode, "
            f"starting over would take ~{ex['rerun_seconds'] / 60:.0f} min and `--resume` "
            f"~{ex['resume_seconds'] / 60:.1f} min ({ex['ratio']:.1f}x less), the resumed run's other "
            "costs (its start, the pool's, finalize, publish) kept as measured at this size, so a little "
            f"low. `--episodes {ex['episodes']}` measures it all.",
            "",
        ]
    lines += [
        f"What durable batches cost an uninterrupted collection: the writer alone on {cost['episodes']:,} "
        f"of these episodes (best of 3) takes {cost['cpu_us_per_frame_plain']:.1f} us of CPU a frame "
        f"without the journal and {cost['cpu_us_per_frame_journaled']:.1f} us with it (wall "
        f"{cost['wall_us_per_frame_plain']:.1f} and {cost['wall_us_per_frame_journaled']:.1f} us: the rest "
        f"is fsync); the episodes take ~{rerun['seconds'] / n / report['frames_per_episode'] * 1e6:.0f} us "
        "of wall time a frame here, and the writer works beside them in the calling process.",
        "",
        f"Load average during the run: {', '.join(f'{x:.2f}' for x in report['load_average'])}.",
        "",
    ]
    return "\n".join(lines)


if __name__ == "__main__":
    main()
