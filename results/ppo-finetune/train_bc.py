"""Stand-in for ``pomdp train`` (not merged when these runs were made): BC of the frame-stack policy.

Same pieces as ``pomdp train`` (``policies.train.data``: resolve + check the version, the policy config
from its features, ``WindowSampler`` k=5 windows), AdamW at the config's preset, then ``save_pretrained``
and a greedy eval from ``left_room`` and ``midpoint``.

    .venv/bin/python results/ppo-finetune/train_bc.py memory-s7-dp-left_room@r1 outputs/bc/memory-s7 \
        --store /tmp/ppo-store
"""

import argparse
import json
from pathlib import Path

import torch

from eval.agents import PolicyAgent
from eval.rollout import evaluate
from policies.framestack import FramestackPolicy
from policies.train.config import TrainConfig
from policies.train.data import build_policy_config, load_training_data, make_sampler
from pomdp_datasets.store import LocalStore


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("dataset")
    parser.add_argument("out")
    parser.add_argument("--store", default=None)
    parser.add_argument("--epochs", type=int, default=30)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    torch.set_num_threads(1)
    torch.manual_seed(args.seed)
    # Plain behaviour cloning, as these runs were made (before the belief loss existed).
    config = TrainConfig(
        policy="framestack", dataset=args.dataset, epochs=args.epochs, seed=args.seed, belief_weight=0.0
    )
    data = load_training_data(args.dataset, LocalStore(args.store) if args.store else None)
    policy_config = build_policy_config(config, data)
    policy = FramestackPolicy(policy_config).train()
    preset = policy_config.get_optimizer_preset()
    optimizer = torch.optim.AdamW(policy.parameters(), lr=preset.lr, weight_decay=preset.weight_decay)
    sampler = make_sampler(policy_config, data, batch_size=256, seed=args.seed)
    for epoch in range(args.epochs):
        for batch in sampler:
            loss, info = policy.forward(batch)
            optimizer.zero_grad()
            loss.backward()
            torch.nn.utils.clip_grad_norm_(policy.parameters(), preset.grad_clip_norm)
            optimizer.step()
        print(f"epoch {epoch + 1} loss {info['ce_loss']:.4f} acc {info['accuracy']:.3f}", flush=True)
    policy.eval()
    out = Path(args.out)
    policy.save_pretrained(out)
    task = data.manifest.env
    report = {"dataset": data.source, "content_hash": data.manifest.content_hash, "epochs": args.epochs}
    for start in ("left_room", "midpoint"):
        result = evaluate(PolicyAgent(policy), task, start, episodes=100, seed=1)
        report[start] = {"success_rate": result.success_rate, "mean_reward": result.mean_reward}
    (out / "bc_report.json").write_text(json.dumps(report, indent=2) + "\n")
    print(json.dumps(report))


if __name__ == "__main__":
    main()
