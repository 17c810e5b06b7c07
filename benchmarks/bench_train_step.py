"""Training-step cost: ``pomdp train``'s step vs a plain PyTorch loop over the same model's modules.

One run collects a DP dataset (Memory S11 from the start room) into a temporary store and, for each
encoder at its default config and default batch size, times two loops over the same batches:

- ours: ``policies.train.loop.train_step`` on batches straight from our sampler (``WindowSampler`` k=1/5,
  ``EpisodeSampler`` for the sequence models): the gather, ``policy.forward`` (batch parsing, padding,
  masked loss, metrics), backward, gradient clipping and the AdamW preset's step;
- plain: the same batches gathered beforehand into ready tensors (int64, pad masks), and a hand-written
  forward through the policy's own modules (encoder, LSTM / attention blocks, head), masked
  cross-entropy, backward, the same clipping and the same AdamW. Before timing, both losses are
  checked equal on one batch, so the two loops compute the same thing.

A third loop times the belief loss: ``train_step`` of the same model with the belief head (the default
``belief_weight``, its targets found from the dataset) on the same batches plus their full states, against
ours without it. Target: belief <= 1.3x ours.

Each loop trains its own copy of the same initial model. Timed in CPU time (``time.process_time``,
one torch thread by default) in short blocks, interleaved, ``--repeats`` times; the median block counts,
so that a busy machine disturbs the ratio little. Target: ours <= 1.2x plain.

    python benchmarks/bench_train_step.py [--episodes 400] [--steps 12] [--repeats 7] [--threads 1]
"""

import argparse
import copy
import json
import statistics
import tempfile
import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

import torch
import torch.nn.functional as F
from lerobot.policies.factory import get_policy_class
from torch.nn.utils import clip_grad_norm_

from collect.collector import CollectRequest, collect
from policies.common.configuration_belief import DEFAULT_BELIEF_WEIGHT
from policies.train.config import ENCODERS, TrainConfig
from policies.train.data import build_policy_config, load_training_data, make_sampler, resolved_batch_size
from policies.train.loop import train_step
from pomdp_datasets.allocator import keep_freed_memory
from pomdp_datasets.sampling import ACTION_IS_PAD, GRID_IS_PAD
from pomdp_datasets.schema import ACTION, DIRECTION, GRID
from pomdp_datasets.store import LocalStore

RESULTS = Path(__file__).parent / "results"
TARGET = 1.2
BELIEF_TARGET = 1.3


def premade(batch: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
    """A sampler batch as ready model inputs: int64 views/directions, a validity mask, the targets."""
    pad = batch[GRID_IS_PAD]
    target = batch[ACTION]
    mask = ~batch[ACTION_IS_PAD] if ACTION_IS_PAD in batch else torch.ones_like(target, dtype=torch.bool)
    return {
        "grid": batch[GRID].long().contiguous(),
        "direction": batch[DIRECTION].long().contiguous(),
        "valid": (~pad).contiguous(),
        "target": target.long().contiguous(),
        "mask": mask.contiguous(),
    }


def plain_logits(policy, encoder: str, x: dict[str, torch.Tensor]) -> torch.Tensor:
    """The model's logits from its modules, no batch contract: windows (B, K, ...) or episodes (B, T, ...)."""
    if encoder == "single":  # (B, 1, 7, 7, 3) -> (B, 1, 7)
        return policy.head(policy.encoder(x["grid"], x["direction"]))
    if encoder == "framestack":  # one stack per row, absent frames masked: (B, 1, K, ...) -> (B, 1, 7)
        grid, direction, valid = x["grid"][:, None], x["direction"][:, None], x["valid"][:, None]
        return policy.head(policy.encoder(grid, direction, valid))
    features = policy.encoder(x["grid"], x["direction"])  # (B, T, 7, 7, 3) -> (B, T, D)
    if encoder == "lstm":
        hidden, _ = policy.lstm(policy.norm(features))
        return policy.head(hidden)  # (B, T, 7)
    t = features.shape[1]
    h = policy.input(features) + policy.position(torch.arange(t))  # whole episodes: step index = t
    for block in policy.blocks:
        h, _ = block(h)
    return policy.head(policy.norm(h))


def plain_loss(policy, encoder: str, x: dict[str, torch.Tensor]) -> torch.Tensor:
    logits = plain_logits(policy, encoder, x)
    ce = F.cross_entropy(logits.flatten(0, 1), x["target"].flatten(), reduction="none")
    mask = x["mask"].flatten()
    return (ce * mask).sum() / mask.sum()


def make_loops(encoder: str, store: LocalStore, ref: str, steps: int) -> tuple[dict, dict]:
    config = TrainConfig(policy=encoder, dataset=ref, belief_weight=0.0)
    data = load_training_data(ref, store)
    policy_config = build_policy_config(config, data)
    batch_size = resolved_batch_size(config, policy_config)
    belief_config = build_policy_config(replace(config, belief_weight=DEFAULT_BELIEF_WEIGHT), data)
    torch.manual_seed(0)
    belief_policy = get_policy_class(config.policy_type)(belief_config).train()
    belief_opt = belief_config.get_optimizer_preset().build(belief_policy.parameters())
    belief_params = list(belief_policy.parameters())
    belief_sampler = make_sampler(belief_config, data, batch_size, seed=0)
    torch.manual_seed(0)
    ours_policy = get_policy_class(config.policy_type)(policy_config).train()
    plain_policy = copy.deepcopy(ours_policy)
    preset = policy_config.get_optimizer_preset()
    ours_opt, plain_opt = preset.build(ours_policy.parameters()), preset.build(plain_policy.parameters())
    ours_params, plain_params = list(ours_policy.parameters()), list(plain_policy.parameters())
    sampler = make_sampler(policy_config, data, batch_size, seed=0)
    # The same batches for both: the first `steps` of epoch 0, again each block.
    first = [b for _, b in zip(range(steps), sampler.batches(0), strict=False)]
    ready = [premade(b) for b in first]
    torch.testing.assert_close(
        ours_policy.forward(first[0])[0], plain_loss(plain_policy, encoder, ready[0]), rtol=1e-5, atol=1e-6
    )

    def ours() -> int:
        n = 0
        for _, batch in zip(range(steps), sampler.batches(0), strict=False):
            train_step(ours_policy, ours_opt, batch, ours_params, preset.grad_clip_norm)
            n += 1
        return n

    def belief() -> int:
        n = 0
        for _, batch in zip(range(steps), belief_sampler.batches(0), strict=False):
            train_step(belief_policy, belief_opt, batch, belief_params, preset.grad_clip_norm)
            n += 1
        return n

    def plain() -> int:
        for x in ready:
            loss = plain_loss(plain_policy, encoder, x)
            plain_opt.zero_grad(set_to_none=True)
            loss.backward()
            clip_grad_norm_(plain_params, preset.grad_clip_norm)
            plain_opt.step()
        return len(ready)

    shape = tuple(first[0][GRID].shape)
    info = {
        "batch_size": batch_size,
        "batch_shape": list(shape),
        "sampler": type(sampler).__name__,
        "belief_targets": len(belief_config.belief.targets),
    }
    return {"ours": ours, "plain": plain, "belief": belief}, info


def median_step_ms(loops: dict[str, Callable[[], int]], repeats: int) -> dict[str, float]:
    """CPU milliseconds per step of each loop: the median of interleaved blocks (order rotates)."""
    names = list(loops)
    runs: dict[str, list[float]] = {name: [] for name in names}
    for name in names:  # warm-up: allocator, thread pool, first-call dispatch
        loops[name]()
    for repeat in range(repeats):
        for name in names[repeat % len(names) :] + names[: repeat % len(names)]:
            start = time.process_time()
            steps = loops[name]()
            runs[name].append(1000 * (time.process_time() - start) / steps)
    return {name: statistics.median(values) for name, values in runs.items()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=400, help="DP episodes to collect (default 400)")
    parser.add_argument("--steps", type=int, default=12, help="steps per timed block (default 12)")
    parser.add_argument("--repeats", type=int, default=7, help="interleaved blocks per loop (default 7)")
    parser.add_argument("--threads", type=int, default=1, help="torch threads (default 1)")
    parser.add_argument(
        "--default-malloc",
        action="store_true",
        help="leave glibc's malloc thresholds alone (commands raise them: pomdp_datasets/allocator.py)",
    )
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    # A process-wide setting: both loops run under it, as pomdp train runs under it.
    tuned = False if args.default_malloc else keep_freed_memory()

    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        store = LocalStore(Path(tmp) / "store")
        request = CollectRequest(env="memory-s11", start="left_room", episodes=args.episodes, seed=0)
        manifest = collect(request, store, progress=False)
        for encoder in ENCODERS:
            loops, info = make_loops(encoder, store, manifest.ref, args.steps)
            ms = median_step_ms(loops, args.repeats)
            items = info["batch_size"]
            rows.append(
                {
                    "encoder": encoder,
                    **info,
                    "ours_ms": ms["ours"],
                    "plain_ms": ms["plain"],
                    "ratio": ms["ours"] / ms["plain"],
                    "ours_samples_per_s": 1000 * items / ms["ours"],
                    "target": TARGET,
                    "belief_ms": ms["belief"],
                    "belief_ratio": ms["belief"] / ms["ours"],
                    "belief_target": BELIEF_TARGET,
                }
            )

    report = {
        "dataset": {"ref": manifest.ref, "episodes": manifest.episodes, "frames": manifest.frames},
        "threads": args.threads,
        "steps_per_block": args.steps,
        "repeats": args.repeats,
        "clock": "process CPU time, median of interleaved blocks",
        "malloc_tuned": tuned,
        "rows": rows,
    }
    RESULTS.mkdir(exist_ok=True)
    suffix = "_default_malloc" if args.default_malloc else ""
    (RESULTS / f"train_step{suffix}.json").write_text(json.dumps(report, indent=2) + "\n")
    lines = [
        f"# Training step ({manifest.ref}: {manifest.frames} frames; {args.threads} torch thread(s), CPU ms, "
        f"median of {args.repeats} interleaved blocks of {args.steps} steps)",
        "",
        "Ours: `train_step` on sampler batches (gather, `policy.forward`, backward, clip, AdamW).",
        "Plain: the same batches pre-made as int64 tensors, a hand-written forward over the same modules,",
        "the same clipping and optimizer. Default configs and batch sizes. glibc malloc thresholds: "
        + ("raised, as `pomdp train` does (all loops)." if tuned else "glibc's defaults (all loops)."),
        f"Belief: ours with the belief loss (weight {DEFAULT_BELIEF_WEIGHT:g}; the head decodes the full",
        "state's varying entries, `targets` of them), its batches carrying their full states.",
        "",
        "| encoder | batch | ours ms/step | plain ms/step | ours / plain | target | ours samples/s "
        "| belief ms/step (targets) | belief / ours | target |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for row in rows:
        shape = "x".join(str(d) for d in row["batch_shape"][:2])
        lines.append(
            f"| {row['encoder']} | {shape} ({row['sampler']}) | {row['ours_ms']:.2f} | "
            f"{row['plain_ms']:.2f} | {row['ratio']:.3f}x | <= {TARGET}x | {row['ours_samples_per_s']:.0f} | "
            f"{row['belief_ms']:.2f} ({row['belief_targets']}) | {row['belief_ratio']:.3f}x | "
            f"<= {BELIEF_TARGET}x |"
        )
    text = "\n".join(lines) + "\n"
    (RESULTS / f"train_step{suffix}.md").write_text(text)
    print(text)


if __name__ == "__main__":
    main()
