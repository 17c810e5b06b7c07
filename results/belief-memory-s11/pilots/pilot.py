"""Pilot behind the default belief weight: one ``pomdp train`` run (``policies.train.train``) evaluated every
``--every`` epochs on ``--episodes`` held-out episodes; prints one JSON line: the first evaluation at 95% /
100% (epoch, training seconds), the curve, the last epoch's belief accuracy per target. ``pilots.jsonl``
holds the lines of the runs in the README; the datasets are ``collect --env memory-s11 --expert dp --start
left_room --episodes 500 --seed 0`` and ``collect --env doorkey-8x8 --expert dp --episodes 500 --seed 0``::

    python results/belief-memory-s11/pilots/pilot.py --policy lstm --w 2 --seed 0 --epochs 30 --store STORE
"""
import argparse, json, shutil, torch
from policies.train import TrainConfig, train
from pomdp_datasets.store import LocalStore
from eval.curves import with_train_time
p = argparse.ArgumentParser()
p.add_argument("--policy", default="lstm"); p.add_argument("--dataset", default="memory-s11-dp-left_room@r1")
p.add_argument("--epochs", type=int, default=30); p.add_argument("--seed", type=int, default=0)
p.add_argument("--w", type=float, default=1.0); p.add_argument("--bs", type=int, default=None)
p.add_argument("--lr", type=float, default=None); p.add_argument("--every", type=int, default=5)
p.add_argument("--episodes", type=int, default=100); p.add_argument("--arg", action="append", default=[])
p.add_argument("--tag", default="x"); p.add_argument("--store", default=None)
p.add_argument("--out", default="outputs/belief-pilots")
a = p.parse_args()
torch.set_num_threads(1)
ov = {}
for kv in a.arg:
    k, v = kv.split("="); ov[k] = json.loads(v)
out = f"{a.out}/{a.tag}-{a.policy}-s{a.seed}"
shutil.rmtree(out, ignore_errors=True)
cfg = TrainConfig(policy=a.policy, dataset=a.dataset, epochs=a.epochs, seed=a.seed, belief_weight=a.w,
                  batch_size=a.bs, lr=a.lr, eval_every=a.every, eval_episodes=a.episodes, save_every=0,
                  out=out, policy_overrides=ov)
res = train(cfg, LocalStore(a.store), progress=False)
recs = with_train_time(res.history)
hit = {}
for r in recs:
    s = r.get("eval_success_rate")
    if s is None: continue
    for th in (0.95, 1.0):
        if s >= th and th not in hit: hit[th] = (r["epoch"], round(r["train_time"], 1))
curve = [(r["epoch"], r.get("eval_success_rate")) for r in recs if r.get("eval_success_rate") is not None]
print(json.dumps({"tag": a.tag, "policy": a.policy, "seed": a.seed, "w": a.w, "bs": a.bs, "lr": a.lr, "ov": ov,
  "to95": hit.get(0.95), "to100": hit.get(1.0), "curve": curve, "final_loss": round(recs[-1]["loss"],4),
  "belief_acc": recs[-1].get("belief_target_accuracy"), "train_s": round(recs[-1]["train_time"],1)}), flush=True)
