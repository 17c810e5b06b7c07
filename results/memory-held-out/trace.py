"""One test-layout episode step by step: what a learner believes about the cue and what it does.

    python results/memory-held-out/trace.py POLICY TASK END START CUE UPPER

runs the policy (greedy) from the first reset seed ``0, 1, 2, ...`` whose layout has that hallway end,
start column, cue and upper choice object (``key`` or ``ball``), and prints per step the action, whether
the cue is in the agent's view, the belief head's probability that the cue is the key, and the action
head's probabilities of turning left and right. With no arguments, writes ``trace.txt`` for the
``runs-guess`` S13Random seed-0 learner on the two test layouts of (end 5, start 5), which it fails, and
the two train layouts beside them, then for the seed-0 learner of ``runs-types-e40-guess-head-belief-seen``
(whose belief is asked for only once seen) on the same four.
"""

import sys
from pathlib import Path

import torch
from failures import group, upper_object  # this folder's scripts (run as a script, its folder is on the path)
from learner import observe
from minigrid.core.constants import OBJECT_TO_IDX

from collect.envs import make_env
from policies.loading import load_policy

HERE = Path(__file__).resolve().parent
ACTIONS = ("left", "right", "forward")
DEFAULT_POLICIES = (
    "outputs/memory-held-out-guess/memory-s13-random-lstm-s0/round-2/policy/final",
    "outputs/memory-held-out-types-e40-guess-head-belief-seen/memory-s13-random-lstm-s0/round-1/policy/final",
)
DEFAULT_CASES = ((5, 5, "ball", "key"), (5, 5, "key", "ball"), (5, 5, "ball", "ball"), (5, 5, "key", "key"))


def find_seed(env, end: int, start: int, cue: str, upper: str, tries: int = 20_000) -> int:
    for seed in range(tries):
        env.reset(seed=seed)
        if (*group(env.unwrapped), upper_object(env.unwrapped)) == (end, start, cue, upper):
            return seed
    raise SystemExit(f"no layout with end {end}, start {start}, cue {cue}, upper {upper} in {tries} seeds")


def trace(policy, task: str, end: int, start: int, cue: str, upper: str) -> list[str]:
    env = make_env(task, "default")
    seed = find_seed(env, end, start, cue, upper)
    cue_target = next(k for k, t in enumerate(policy.config.belief_targets) if t.name.startswith("cell(1,"))
    key_class = policy.config.belief_targets[cue_target].classes.index(OBJECT_TO_IDX["key"])
    obs, _ = env.reset(seed=seed)
    policy.reset()
    right_turn = "up" if cue == upper else "down"
    lines = [f"{task} seed {seed}: end {end}, start {start}, cue {cue}, upper {upper} (right: {right_turn})"]
    cue_cell = (1, env.unwrapped.height // 2 - 1)
    done, t = False, 0
    with torch.no_grad():
        while not done:
            features = observe(policy, obs)
            actions = policy.action_logits(features)[0].softmax(-1)
            p_key = policy.belief_logits(features)[0, cue_target].softmax(-1)[key_class]
            action = int(actions.argmax())
            seen = "cue in view" if env.unwrapped.agent_sees(*cue_cell) else "           "
            lines.append(
                f"  step {t}: {ACTIONS[action] if action < 3 else action:>7}  {seen}  "
                f"P(cue is key) {p_key:.2f}  P(left) {actions[0]:.2f} P(right) {actions[1]:.2f}"
            )
            obs, reward, terminated, truncated, _ = env.step(action)
            done, t = terminated or truncated, t + 1
    lines.append(f"  {'success' if reward > 0 else 'failure'} after {t} steps")
    return lines


def main(argv: list[str]) -> None:
    if argv:
        policy_path, task, *rest = argv
        cases = [(int(rest[0]), int(rest[1]), rest[2], rest[3])]
        policy = load_policy(policy_path).eval()
        print("\n".join(line for case in cases for line in trace(policy, task, *case)))
        return
    lines = []
    for path in DEFAULT_POLICIES:
        policy = load_policy(HERE.parent.parent / path).eval()
        lines.append(f"policy {path}")
        for case in DEFAULT_CASES:
            lines += trace(policy, "memory-s13-random", *case)
    (HERE / "trace.txt").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main(sys.argv[1:])
