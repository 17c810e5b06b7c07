"""Whether a learner's belief about the turn is right where its action is wrong: ``python
results/memory-held-out/junction.py``.

For the S13Random LSTM learners with the `relations` targets (``runs-relations-e40-guess/``, whose action
head reads the LSTM state, and ``runs-relations-e40-guess-head-belief/``, whose head reads the belief),
runs one greedy episode from every layout of the task (the first reset seed that reaches it) and reads
the belief head's ``P(same_type[0,1])`` (the cue matches the upper choice object, so the correct turn is
up) at the first step the agent stands in the junction's column. Writes ``junction.txt``: per learner and
split, the layouts solved, those whose belief is on the right side of 0.5 there, and those failed with
the belief right; then each failed test layout. Needs the runs' stores under ``outputs/``.
"""

import json
from pathlib import Path

import torch
from failures import group, layouts  # this folder's scripts
from learner import observe

from collect.envs import make_env
from policies.loading import load_policy
from pomdp_datasets.layouts import layout_split

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent.parent
TASK = "memory-s13-random"
RUNS = ("runs-relations-e40-guess", "runs-relations-e40-guess-head-belief")


def episode(policy, env, seed: int) -> tuple[bool, float | None]:
    """(success, P(same_type[0,1]) at the first step in the junction's column, None if never there)."""
    names = [t.name for t in policy.config.belief_targets]
    target = names.index("same_type[0,1]")
    match = policy.config.belief_targets[target].classes.index(1)
    obs, _ = env.reset(seed=seed)
    junction = group(env.unwrapped)[0] + 1
    policy.reset()
    belief, done = None, False
    with torch.no_grad():
        while not done:
            features = observe(policy, obs)
            if belief is None and env.unwrapped.agent_pos[0] == junction:
                belief = float(policy.belief_logits(features)[0, target].softmax(-1)[match])
            action = int(policy.action_logits(features)[0].argmax())
            obs, reward, terminated, truncated, _ = env.step(action)
            done = terminated or truncated
    return reward > 0, belief


def learner_lines(policy_path: Path, found: dict[tuple, tuple[int, str]]) -> list[str]:
    policy = load_policy(policy_path).eval()
    env = make_env(TASK, "default")
    counts = {split: [0, 0, 0, 0] for split in ("train", "test")}  # layouts, solved, belief right, both
    failed = []
    for layout, (seed, digest) in sorted(found.items()):
        solved, belief = episode(policy, env, seed)
        up = layout[2] == layout[3]
        right = belief is not None and (belief > 0.5) == up
        split = layout_split(digest)
        count = counts[split]
        for i, add in enumerate((1, solved, right, right and not solved)):
            count[i] += add
        if split == "test" and not solved:
            at = "never in the junction's column" if belief is None else f"P(match) {belief:.2f} there"
            turn = "up" if up else "down"
            failed.append(
                f"    failed test layout (end, start, cue, upper) {layout}: correct turn {turn}, {at}"
            )
    lines = [str(policy_path.relative_to(ROOT))]
    for split, (n, solved, right, both) in counts.items():
        lines.append(
            f"  {split}: {n} layouts, {solved} solved, belief right at the junction in {right}, "
            f"failed with the belief right {both}"
        )
    return lines + failed


def main() -> None:
    found = layouts(TASK)
    lines = []
    for runs in RUNS:
        for folder in sorted((HERE / runs).glob(f"{TASK}-lstm-s*")):
            last = (folder / "rounds.jsonl").read_text().splitlines()[-1]
            policy = ROOT / json.loads(last)["policy"]
            lines += learner_lines(policy, found)
    (HERE / "junction.txt").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
