"""The A2D expert: look (the DP on the learnable env), then go (the DP on the real env).

A2D (Warrington et al., 2021) adapts the full-state expert to what the learner can imitate. Here the
adaptation lives in the learned reward of ``collect.experts.learnable_env``: ``R(s)`` over the learner's
information states (pose and the cue's age), learned from the learner's own returns. The expert has two
parts and a chooser:

- *look*: the finite-horizon DP on the learnable env (``LookPlanner``): it steers to the information state
  from which the learner does best (or onto the right choice cell, never the wrong one);
- *go*: the optimal DP expert on the real env (``DPExpert``);
- the chooser. ``fixed`` (the study's simplified one): look for the first ``look_steps`` steps, then go.
  ``stop``: look until handing over is worth at least as much as looking on (optimal stopping on the
  learnable env, at most ``look_steps`` steps), then go.

With no learned reward (every ``R(s) = 0``) looking never beats handing over and ties go to go's action,
so the expert *is* the DP expert: A2D's round 0. ``temperature > 0`` draws look decisions from a softmax of
their values instead (A2D's stochastic expert, to explore); the draws are seeded by ``seed`` and the
episode's reset seed, so a collection is reproducible whatever its worker count.
"""

import json
from pathlib import Path

import numpy as np

from collect.envs.registry import get_task
from collect.experts.dp import DPExpert
from collect.experts.learnable_env import DEFAULT_MEMORY_CAP, CueTracker, LearnedReward, memory_layout
from collect.experts.look_planner import STOP, UNSEEN_HANDOVERS, LookPlanner
from pomdp_datasets.errors import BadInputError, bad_choice, check_whole

DEFAULT_LOOK_STEPS = 12
CHOOSERS = ("stop", "fixed")
PLANNER_CACHE = 32
_PLANNERS: dict[tuple, LookPlanner] = {}


def load_reward(reward: dict | str | None, width: int, memory_cap: int) -> LearnedReward:
    """A learned reward from a table (``LearnedReward.to_dict``), a JSON file's path, or None (all 0).

    Raises:
        BadInputError: An unreadable file, a malformed table, or one for another grid width.
    """
    if reward is None:
        return LearnedReward(width, memory_cap=memory_cap)
    if isinstance(reward, str):
        try:
            reward = json.loads(Path(reward).read_text())
        except (OSError, json.JSONDecodeError) as err:
            raise BadInputError(f"cannot read the a2d reward table {reward!r}: {err}") from err
    if not isinstance(reward, dict):
        raise BadInputError(f"bad a2d reward {reward!r}: give a table, a JSON file or nothing")
    table = LearnedReward.from_dict(reward)
    if table.width != width:
        raise BadInputError(f"the a2d reward table is for width {table.width}, this task's grid is {width}")
    return table


def _whole(name: str, value: object, low: int) -> None:
    check_whole(f"a2d {name}", value, low)


class A2DExpert:
    """Look on the learnable env, then go optimally (module docstring).

    Args:
        task: A Memory task name.
        reward: The learned reward: a ``LearnedReward.to_dict`` table, a path to its JSON, or None (all 0:
            the DP expert).
        look_steps: The look phase's horizon: its length (``fixed``) or its longest (``stop``).
        chooser: ``stop`` or ``fixed``.
        temperature: 0: greedy look; > 0: softmax look at this temperature.
        seed: Seed of the softmax draws (with each episode's reset seed).
        memory_cap: Cap of the cue's age in the information state, when no table is given.
        unseen_handover: What the look planner takes ending the look before the cue is seen to be worth:
            ``learned`` (the learned ``R``) or ``guess`` (what a learner that has not seen the cue gets
            from go's data; ``collect.experts.look_planner.LookPlanner``).

    Raises:
        BadInputError: Not a Memory task, or a bad parameter.
    """

    name = "a2d"

    def __init__(
        self,
        task: str,
        reward: dict | str | None = None,
        look_steps: int = DEFAULT_LOOK_STEPS,
        chooser: str = "stop",
        temperature: float = 0.0,
        seed: int = 0,
        memory_cap: int = DEFAULT_MEMORY_CAP,
        unseen_handover: str = "learned",
    ):
        spec = get_task(task)
        if spec.family != "memory":
            raise BadInputError(f"the a2d expert is for Memory tasks, not {task!r}")
        _whole("look_steps", look_steps, 0)
        _whole("seed", seed, 0)
        _whole("memory_cap", memory_cap, 1)
        if chooser not in CHOOSERS:
            raise bad_choice("a2d chooser", chooser, CHOOSERS)
        if unseen_handover not in UNSEEN_HANDOVERS:
            raise bad_choice("a2d unseen_handover", unseen_handover, UNSEEN_HANDOVERS)
        if isinstance(temperature, bool) or not isinstance(temperature, int | float) or temperature < 0:
            raise BadInputError(f"bad a2d temperature {temperature!r}; it must be >= 0")
        self.task, self.look_steps, self.chooser = task, look_steps, chooser
        self.temperature, self.seed = float(temperature), seed
        self.unseen_handover = unseen_handover
        self.reward = load_reward(reward, spec.size, memory_cap)
        self._fingerprint = self.reward.fingerprint()
        self.go = DPExpert(task)
        self.tracker = CueTracker(self.reward.memory_cap)
        self._grid = None
        self._step = 0
        self._handed_over = False
        self._rng = np.random.default_rng(seed)

    def params(self) -> dict:
        """JSON-able parameters, the learned reward table included (and its sha256)."""
        table = self.reward.to_dict()
        return {
            "task": self.task,
            "method": "look (finite-horizon DP on the learned-reward env), then go (the dp expert)",
            "look_steps": self.look_steps,
            "chooser": self.chooser,
            "temperature": self.temperature,
            "seed": self.seed,
            "memory_cap": self.reward.memory_cap,
            "unseen_handover": self.unseen_handover,
            "reward_sha256": self._fingerprint,
            "reward_states": len(table["values"]),
            "reward": table,
        }

    def _planner(self, layout) -> LookPlanner:
        key = (layout, self._fingerprint, self.look_steps, self.chooser, self.unseen_handover)
        planner = _PLANNERS.get(key)
        if planner is None:
            if len(_PLANNERS) >= PLANNER_CACHE:
                _PLANNERS.clear()
            planner = _PLANNERS[key] = LookPlanner(
                layout, self.reward, self.look_steps, self.chooser == "stop", self.unseen_handover
            )
        return planner

    def reset(self, env) -> None:
        """Plan the episode ``env`` was just reset to."""
        u = env.unwrapped
        self.go.reset(u)
        self._grid = u.grid
        self.tracker.reset(u)
        self._planner_now = self._planner(memory_layout(u))
        self._step = int(u.step_count)
        self._handed_over = False
        state = u.np_random.bit_generator.state["state"]["state"]
        self._rng = np.random.default_rng([self.seed, state & (2**64 - 1), state >> 64])

    def observe(self, env) -> int:
        """Follow the env to its current step; returns the information state.

        Call it after every step that others took (``act`` calls it too).

        Raises:
            RuntimeError: Steps were taken since the last call that it was not told of.
        """
        u = env.unwrapped
        if u.grid is not self._grid:
            self.reset(u)
        now = int(u.step_count)
        if now == self._step + 1:
            self.tracker.step(u)
            self._step = now
        elif now != self._step:
            raise RuntimeError(f"a2d expert: observe() every step (last seen step {self._step}, now {now})")
        return self.tracker.state

    def seen(self) -> bool:
        """Whether the cue has been visible in this episode so far."""
        return self.tracker.m > 0

    @property
    def looking(self) -> bool:
        return not self._handed_over

    def act(self, env) -> int:
        """A look action, or go's once the chooser has handed over."""
        u = env.unwrapped
        state = self.observe(u)
        go = self.go.act(u)
        if self._handed_over:
            return go
        choice = self._planner_now.decide(
            state, self.look_steps - self._step, go, self.temperature, self._rng
        )
        if choice == STOP:
            self._handed_over = True
            return go
        return choice
