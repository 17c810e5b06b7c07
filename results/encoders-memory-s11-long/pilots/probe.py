"""Quick probe: BC on memory-s11 left_room, held-out whole-episode accuracy."""
import argparse, time, torch, json
from policies.train.config import TrainConfig
from policies.train.data import load_training_data, build_policy_config
from lerobot.policies.factory import get_policy_class
from pomdp_datasets.store import LocalStore
from pomdp_datasets.sampling import EpisodeSampler
from pomdp_datasets.schema import ACTION

p = argparse.ArgumentParser()
p.add_argument("--policy", default="lstm"); p.add_argument("--episodes", type=int, default=500)
p.add_argument("--updates", type=int, default=800); p.add_argument("--bs", type=int, default=32)
p.add_argument("--lr", type=float, default=1e-3); p.add_argument("--forget", type=float, default=None)
p.add_argument("--seed", type=int, default=0); p.add_argument("--every", type=int, default=100)
p.add_argument("--arg", action="append", default=[]); p.add_argument("--posstd", type=float, default=None)
a = p.parse_args()
torch.set_num_threads(1); torch.manual_seed(a.seed)
store = LocalStore("/tmp/probe/store")
ov = {}
for kv in a.arg:
    k, v = kv.split("=")
    try: v = int(v)
    except ValueError:
        try: v = float(v)
        except ValueError: pass
    ov[k] = v
cfg = TrainConfig(policy=a.policy, dataset="p-s0@r1", lr=a.lr, policy_overrides=ov)
data = load_training_data("p-s0@r1", store)
held = load_training_data("p-s1@r1", store)
pc = build_policy_config(cfg, data)
policy = get_policy_class(pc.type)(pc)
if a.forget is not None:
    for name, prm in policy.lstm.named_parameters():
        if name.startswith("bias"):
            h = prm.shape[0] // 4
            with torch.no_grad():
                prm[h:2*h].fill_(a.forget / 2)  # both bias_ih and bias_hh
if a.posstd is not None:
    torch.nn.init.normal_(policy.position.weight, std=a.posstd)
opt = torch.optim.AdamW(policy.parameters(), lr=a.lr, weight_decay=1e-4)
tr = EpisodeSampler(data.tensors, batch_size=a.bs, seed=a.seed)
hs = EpisodeSampler(held.tensors, batch_size=500, seed=0, shuffle=False)
g = torch.Generator().manual_seed(a.seed)
def evaluate():
    policy.eval(); ok = 0; n = 0; dec = 0
    with torch.no_grad():
        for i in range(0, 1000, 250):
            b = hs.batch(torch.arange(i, i + 250))
            from policies.common.batch import parse_batch
            steps = parse_batch(b, getattr(pc, "fps", None))
            logits = policy.sequence_logits(steps)
            pred = logits.argmax(-1)
            valid = ~b["action_is_pad"]
            wrong = ((pred != b[ACTION]) & valid).any(1)
            ok += int((~wrong).sum()); n += 250
    policy.train(); return ok / n
start = time.time(); u = 0; losses = []
while u < a.updates:
    perm = torch.randperm(a.episodes, generator=g)
    for i in range(0, a.episodes - a.bs + 1, a.bs):
        batch = tr.batch(perm[i:i + a.bs])
        loss, info = policy.forward(batch)
        opt.zero_grad(); loss.backward(); torch.nn.utils.clip_grad_norm_(policy.parameters(), 10.0); opt.step()
        losses.append(info["ce_loss"]); u += 1
        if u % a.every == 0:
            print(json.dumps({"u": u, "loss": round(sum(losses[-a.every:]) / a.every, 4), "heldout_ep_acc": evaluate(), "s": round(time.time() - start)}), flush=True)
        if u >= a.updates: break
