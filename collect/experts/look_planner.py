"""The look planner: the finite-horizon DP on the learnable env (``collect.experts.learnable_env``)."""

import math

import numpy as np

from collect.experts.learnable_env import (
    END_FAILURE,
    MOVES,
    WALK,
    LearnedReward,
    MemoryLayout,
    next_memory,
)

STOP = -1  # "hand over now"
TIE = 1e-9
UNSEEN_HANDOVERS = ("learned", "guess")


class LookPlanner:
    """The finite-horizon DP on the learnable env of one layout.

    ``q[h][s, a]`` (``a`` over ``MOVES``) is the learnable env's discounted return of ``a`` then optimal
    play with ``h`` steps left: ``gamma * end`` if ``a`` ends the episode (``end`` = ``wrong_reward`` on the
    wrong cell, ``R(s')`` on the right one), else ``gamma * V[h-1](s')``. With ``stop`` the agent may also
    hand over at any step, worth ``R(s)``: ``V[h](s) = max(R(s), max_a q[h][s, a])`` (``V[0] = R``);
    without it the look phase runs exactly ``horizon`` steps: ``V[h](s) = max_a q[h][s, a]`` for ``h >= 1``.

    ``unseen="guess"`` values every end of the look phase in a state whose cue is still unseen (``m = 0``: a
    handover, the horizon running out, the right cell entered) at a guess, ``(1 + wrong_reward) / 2``,
    instead of ``R``. After a handover the data shows the go expert, which acts on the cue: a learner
    that has not seen it can only guess at that turn, whatever its own return ``R(s)`` from there (it may
    look by itself). ``"learned"`` keeps ``R`` there.
    """

    def __init__(
        self, layout: MemoryLayout, reward: LearnedReward, horizon: int, stop: bool, unseen: str = "learned"
    ):
        if unseen not in UNSEEN_HANDOVERS:
            raise ValueError(f"unseen must be one of {', '.join(UNSEEN_HANDOVERS)}, got {unseen!r}")
        self.horizon, self.stop = horizon, stop
        cap = reward.memory_cap
        poses = layout.width * layout.height * 4
        n = poses * (cap + 1)
        # Transitions of every (pose, m) state, vectorized: (n, 3) next state and end type.
        nxt = np.zeros((n, 3), np.int64)
        end = np.zeros((n, 3), np.int8)
        m_now = np.arange(n) % (cap + 1)
        for pose in range(poses):
            for j, a in enumerate(MOVES):
                p = layout.move(pose, a)
                visible = layout.visible[p]
                rows = slice(pose * (cap + 1), (pose + 1) * (cap + 1))
                ages = np.array([next_memory(int(m), visible, cap) for m in m_now[rows]])
                nxt[rows, j] = p * (cap + 1) + ages
                end[rows, j] = layout.end(p)
        # What ending the look phase in each state is worth: R, or a guess where the cue is unseen.
        self.handover = np.zeros(n)
        for s, v in reward.values.items():
            if s < n:
                self.handover[s] = v
        if unseen == "guess":
            self.handover[m_now == 0] = (1 + reward.wrong_reward) / 2
        end_value = np.where(end == END_FAILURE, reward.wrong_reward, self.handover[nxt])
        self.q: list[np.ndarray] = [np.zeros((n, 3))]
        value = self.handover.copy()
        for _ in range(horizon):
            q = reward.gamma * np.where(end == WALK, value[nxt], end_value)
            self.q.append(q)
            value = np.maximum(self.handover, q.max(1)) if stop else q.max(1)

    def decide(self, s: int, to_go: int, preferred: int, temperature: float, rng: np.random.Generator) -> int:
        """``STOP`` (hand over) or an action of ``MOVES`` from ``s`` with ``to_go`` look steps left.

        Greedy: the best of stopping (if allowed) and the moves; ties go to stopping, then to
        ``preferred``, then in ``MOVES`` order. ``temperature > 0``: a softmax draw over the same options.
        """
        if to_go <= 0:
            return STOP
        options = list(MOVES)
        values = [float(v) for v in self.q[to_go][s]]
        if self.stop:
            options.insert(0, STOP)
            values.insert(0, float(self.handover[s]))
        if temperature > 0:
            top = max(values)
            weights = [math.exp((v - top) / temperature) for v in values]
            total = sum(weights)
            return options[int(rng.choice(len(options), p=[w / total for w in weights]))]
        top = max(values)
        if self.stop and values[0] >= top - TIE:
            return STOP
        if preferred in options and values[options.index(preferred)] >= top - TIE:
            return preferred
        return options[next(i for i, v in enumerate(values) if v >= top - TIE)]
