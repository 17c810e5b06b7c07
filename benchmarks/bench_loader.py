"""Training-loader speed: our samplers vs a minimal in-memory gather vs LeRobotDataset, on the same data.

One run writes a synthetic dataset (episodes of 6-40 frames, ~50k frames) with the pyarrow writer,
publishes it to a temporary store, and times on it, in this one process:

- windows (k=5, the frame stack): ``WindowSampler`` over whole epochs; the minimal gather of the same
  batch content from the same in-memory tensors (random frames, windows clamped to the episode start:
  grid, direction, pad mask, target action, timestamp), written with ``index_select`` and with plain
  ``grid[idx[:, None] + offsets]`` advanced indexing; ``LeRobotDataset`` with ``delta_timestamps``
  through a torch ``DataLoader`` (``num_workers=0``, a few thousand samples only: it is slow).
- whole episodes: ``EpisodeSampler``; the same minimal gather; per-episode slices and ``pad_sequence``.

Each timed loop (one epoch's worth of batches) runs ``--repeats`` times, interleaved, and the best run
counts: short runs, many of them, so that a busy machine disturbs the ratio little. One torch thread by
default (``--threads``): these are small gathers, where the thread pool only adds overhead.
Targets: windows >= 0.9x the minimal gather and >= 10x LeRobot; episodes >= 0.9x the minimal gather.

    python benchmarks/bench_loader.py [--frames 50000] [--batch-size 256] [--lerobot-samples 1500]
"""

import argparse
import json
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import datasets
import numpy as np
import report_folder  # beside this script (run as python benchmarks/NAME.py)
import torch
from torch.nn.utils.rnn import pad_sequence

from pomdp_datasets import schema
from pomdp_datasets.episode import Episode
from pomdp_datasets.loader import EpisodeTensors
from pomdp_datasets.manifest import Manifest
from pomdp_datasets.sampling import EpisodeSampler, WindowSampler
from pomdp_datasets.store import LocalStore
from pomdp_datasets.v3_writer import V3Writer

K = 5
MIN_LENGTH, MAX_LENGTH = 6, 40
TARGETS = {"windows_vs_gather": 0.9, "windows_vs_lerobot": 10.0, "episodes_vs_gather": 0.9}


def synthetic_episodes(frames: int, seed: int) -> list[Episode]:
    rng = np.random.default_rng(seed)
    episodes, total = [], 0
    while total < frames:
        n = int(rng.integers(MIN_LENGTH, MAX_LENGTH + 1))
        last = np.arange(n) == n - 1
        episodes.append(
            Episode(
                seed=len(episodes),
                task="go",
                grid=rng.integers(0, 11, (n, 7, 7, 3), dtype=np.uint8),
                direction=rng.integers(0, 4, n),
                env_state=rng.integers(0, 11, (n, schema.env_state_size(11, 11)), dtype=np.uint8),
                action=rng.integers(0, 7, n),
                reward=last.astype(np.float32),
                done=last,
                success=last,
            )
        )
        total += n
    return episodes


def publish(store: LocalStore, episodes: list[Episode]) -> str:
    def manifest(version: str) -> Manifest:
        return Manifest(
            name="bench-loader",
            version=version,
            parent=None,
            env="synthetic",
            env_id="none",
            start="default",
            expert="random",
            expert_params={},
            seed=0,
            episode_seeds=[ep.seed for ep in episodes],
            episodes=len(episodes),
            frames=sum(len(ep) for ep in episodes),
            success_rate=1.0,
            mean_length=float(np.mean([len(ep) for ep in episodes])),
            package_version="bench",
            git_commit=None,
            created="bench",
            command=["bench_loader"],
            lerobot_codebase_version=schema.CODEBASE_VERSION,
        )

    with store.staging() as staged:
        writer = V3Writer(staged, schema.episode_features(11, 11))
        for i in range(0, len(episodes), 500):
            writer.add(episodes[i : i + 500])
        writer.finalize()
        return store.publish(staged, manifest).ref


def best_rate(loops: dict[str, Callable[[], int]], repeats: int) -> dict[str, float]:
    """Items per second of each loop (it returns how many items it produced), best of interleaved runs.

    The order rotates every repeat, so that no loop always runs after the same other one (the allocator
    state one loop leaves behind shows in the next one's time).
    """
    names = list(loops)
    runs: dict[str, list[float]] = {name: [] for name in names}
    for repeat in range(repeats):
        for name in names[repeat % len(names) :] + names[: repeat % len(names)]:
            start = time.perf_counter()
            items = loops[name]()
            runs[name].append(items / (time.perf_counter() - start))
    return {name: max(rates) for name, rates in runs.items()}


def window_loops(data: EpisodeTensors, batch_size: int, epochs: int) -> dict[str, Callable[[], int]]:
    sampler = WindowSampler(data, k=K, batch_size=batch_size, seed=0)
    n, offsets = data.num_frames, torch.arange(1 - K, 1)
    first_of = data.episode_start
    grid_rows = data.grid.view(n, -1)
    generator = torch.Generator().manual_seed(0)
    batches = epochs * len(sampler)

    def ours() -> int:
        count = 0
        for _ in range(epochs):
            for batch in sampler:
                count += batch["index"].shape[0]
        return count

    def minimal(select: bool) -> Callable[[], int]:
        def loop() -> int:
            for _ in range(batches):
                idx = torch.randint(n, (batch_size,), generator=generator)
                query = idx[:, None] + offsets
                if select:
                    first = first_of.index_select(0, idx)[:, None]
                    pad = query < first
                    flat = torch.maximum(query, first).view(-1)
                    grid = grid_rows.index_select(0, flat).view(batch_size, K, 7, 7, 3)
                    direction = data.direction.index_select(0, flat).view(batch_size, K)
                    action = data.action.index_select(0, idx)
                    timestamp = data.timestamp.index_select(0, idx)
                else:
                    first = first_of[idx][:, None]
                    pad = query < first
                    query = torch.maximum(query, first)
                    grid, direction = data.grid[query], data.direction[query]
                    action, timestamp = data.action[idx], data.timestamp[idx]
                del grid, direction, pad, action, timestamp
            return batches * batch_size

        return loop

    return {"ours": ours, "gather_index_select": minimal(True), "gather_advanced_indexing": minimal(False)}


def episode_loops(data: EpisodeTensors, batch_size: int, epochs: int) -> dict[str, Callable[[], int]]:
    sampler = EpisodeSampler(data, batch_size=batch_size, seed=0)
    e, n = data.num_episodes, data.num_frames
    grid_rows = data.grid.view(n, -1)
    generator = torch.Generator().manual_seed(0)
    batches = epochs * len(sampler)

    def ours() -> int:
        count = 0
        for _ in range(epochs):
            for batch in sampler:
                count += batch["episode_index"].shape[0]
        return count

    def gather() -> int:
        for _ in range(batches):
            ids = torch.randint(e, (batch_size,), generator=generator)
            lengths = data.lengths.index_select(0, ids)
            steps = torch.arange(int(lengths.max()))
            pad = steps[None, :] >= lengths[:, None]
            starts = data.starts.index_select(0, ids)
            flat = (starts[:, None] + torch.minimum(steps[None, :], (lengths - 1)[:, None])).view(-1)
            grid = grid_rows.index_select(0, flat)
            direction, action = data.direction.index_select(0, flat), data.action.index_select(0, flat)
            timestamp = data.timestamp.index_select(0, flat.view(batch_size, -1)[:, -1])
            del grid, direction, action, pad, timestamp
        return batches * batch_size

    def pad_sequences() -> int:
        starts, lengths = data.starts.tolist(), data.lengths.tolist()
        for _ in range(batches):
            ids = torch.randint(e, (batch_size,), generator=generator).tolist()
            spans = [slice(starts[i], starts[i] + lengths[i]) for i in ids]
            grid = pad_sequence([data.grid[s] for s in spans], batch_first=True)
            direction = pad_sequence([data.direction[s] for s in spans], batch_first=True)
            action = pad_sequence([data.action[s] for s in spans], batch_first=True, padding_value=-1)
            del grid, direction, action
        return batches * batch_size

    return {"ours": ours, "gather_index_select": gather, "pad_sequence": pad_sequences}


def lerobot_rate(root: Path, batch_size: int, samples: int) -> tuple[float, float]:
    """Seconds to open the dataset, and samples/s of its windows through a DataLoader."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    deltas = [i / schema.FPS for i in range(1 - K, 1)]
    start = time.perf_counter()
    dataset = LeRobotDataset(
        "local/bench-loader", root=root, delta_timestamps={schema.GRID: deltas, schema.DIRECTION: deltas}
    )
    opened = time.perf_counter() - start
    loader = torch.utils.data.DataLoader(
        dataset,
        batch_size=batch_size,
        shuffle=True,
        num_workers=0,
        generator=torch.Generator().manual_seed(0),
    )
    count, start = 0, time.perf_counter()
    for batch in loader:
        count += batch[schema.GRID].shape[0]
        if count >= samples:
            break
    return opened, count / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=50_000)
    parser.add_argument("--batch-size", type=int, default=256)
    parser.add_argument("--episode-batch-size", type=int, default=32)
    parser.add_argument("--epochs", type=int, default=1, help="epochs per timed run")
    parser.add_argument("--repeats", type=int, default=30)
    parser.add_argument("--lerobot-samples", type=int, default=1500)
    parser.add_argument("--threads", type=int, default=1, help="torch threads (both sides alike)")
    report_folder.add_argument(parser)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    with tempfile.TemporaryDirectory() as tmp:
        datasets.config.HF_DATASETS_CACHE = Path(tmp) / "hf-datasets"  # keep LeRobot's Arrow cache here
        store = LocalStore(Path(tmp) / "store")
        start = time.perf_counter()
        ref = publish(store, synthetic_episodes(args.frames, seed=0))
        write_s = time.perf_counter() - start
        start = time.perf_counter()
        data = EpisodeTensors.from_store(ref, store=store)
        load_s = time.perf_counter() - start
        windows = best_rate(window_loops(data, args.batch_size, args.epochs), args.repeats)
        episodes = best_rate(episode_loops(data, args.episode_batch_size, args.epochs), args.repeats)
        lerobot_open_s, windows["lerobot"] = lerobot_rate(
            store.path(ref), args.batch_size, args.lerobot_samples
        )
    report = {
        "frames": data.num_frames,
        "episodes": data.num_episodes,
        "mean_episode_length": data.num_frames / data.num_episodes,
        "k": K,
        "batch_size": args.batch_size,
        "episode_batch_size": args.episode_batch_size,
        "torch_threads": torch.get_num_threads(),
        "seconds": {"write_and_publish": write_s, "load_verified": load_s, "lerobot_open": lerobot_open_s},
        "windows_per_second": windows,
        "episodes_per_second": episodes,
        "ratios": {
            "windows_vs_gather": windows["ours"] / windows["gather_index_select"],
            "windows_vs_advanced_indexing": windows["ours"] / windows["gather_advanced_indexing"],
            "windows_vs_lerobot": windows["ours"] / windows["lerobot"],
            "episodes_vs_gather": episodes["ours"] / episodes["gather_index_select"],
            "episodes_vs_pad_sequence": episodes["ours"] / episodes["pad_sequence"],
        },
        "targets": TARGETS,
    }
    results = report_folder.folder(args)
    (results / "loader.json").write_text(json.dumps(report, indent=2) + "\n")
    lines = markdown(report, args.repeats)
    (results / "loader.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


def markdown(report: dict, repeats: int) -> list[str]:
    w, e, r = report["windows_per_second"], report["episodes_per_second"], report["ratios"]
    s = report["seconds"]
    return [
        f"# Training loader ({report['frames']} frames, {report['episodes']} episodes of "
        f"{MIN_LENGTH}-{MAX_LENGTH} frames, best of {repeats}, {report['torch_threads']} torch threads)",
        "",
        f"Windows: k={K}, batch {report['batch_size']}.",
        "",
        "| windows | samples/s | ours vs it | target |",
        "|---|---|---|---|",
        f"| ours: `WindowSampler` (epochs, shuffled) | {w['ours']:.0f} | 1.00x | |",
        f"| minimal gather, `index_select` | {w['gather_index_select']:.0f} | {r['windows_vs_gather']:.2f}x "
        f"| >= {TARGETS['windows_vs_gather']}x |",
        f"| minimal gather, `grid[idx[:, None] + offsets]` | {w['gather_advanced_indexing']:.0f} "
        f"| {r['windows_vs_advanced_indexing']:.2f}x | |",
        f"| `LeRobotDataset` + `delta_timestamps`, DataLoader (num_workers=0) | {w['lerobot']:.0f} "
        f"| {r['windows_vs_lerobot']:.1f}x | >= {TARGETS['windows_vs_lerobot']:.0f}x |",
        "",
        f"Whole episodes: batch {report['episode_batch_size']}, padded at the end.",
        "",
        "| episodes | episodes/s | ours vs it | target |",
        "|---|---|---|---|",
        f"| ours: `EpisodeSampler` (epochs, shuffled) | {e['ours']:.0f} | 1.00x | |",
        f"| minimal gather, `index_select` | {e['gather_index_select']:.0f} | {r['episodes_vs_gather']:.2f}x "
        f"| >= {TARGETS['episodes_vs_gather']}x |",
        f"| per-episode slices + `pad_sequence` | {e['pad_sequence']:.0f} "
        f"| {r['episodes_vs_pad_sequence']:.2f}x | |",
        "",
        f"Load (sha256-verified against the manifest): {s['load_verified']:.2f} s; "
        f"`LeRobotDataset` open: {s['lerobot_open']:.2f} s; write + publish: {s['write_and_publish']:.2f} s.",
    ]


if __name__ == "__main__":
    main()
