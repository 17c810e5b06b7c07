"""What ``evaluate`` runs: a small agent interface and its adapters (LeRobot policy, DP expert, random).

An agent acts for a batch of envs at once. ``reset(seeds)`` starts a batch of episodes (one seed per
env, so that an agent's randomness can follow the episode, not the batch), ``act(obs, envs, active)``
returns one action per env: ``obs`` is the batch of MiniGrid observations (``image`` (B, 7, 7, 3) uint8,
``direction`` (B,)), ``envs`` the gymnasium envs themselves where the rollout runs them in this process
(else None), ``active`` (B,) bool marks the envs still running (actions for the others are ignored).
"""

from collections.abc import Sequence
from typing import Protocol, runtime_checkable

import gymnasium as gym
import numpy as np
import torch

from collect.experts import make_expert
from policies.common.batch import env_step_batch
from policies.loading import load_policy
from pomdp_datasets.errors import BadInputError
from pomdp_datasets.schema import ACTION, DIRECTION, ENV_STATE, FPS, GRID

BUILTIN_AGENTS = ("dp", "bot", "random")


@runtime_checkable
class Agent(Protocol):
    """An agent that acts for a batch of envs (see the module docstring)."""

    name: str

    def prepare(
        self,
        task: str,
        observation_space: gym.spaces.Dict,
        action_space: gym.Space,
        max_steps: int,
        full_state: bool,
    ) -> None:
        """Check that the agent can act in one env of ``task`` with these spaces, episodes of up to
        ``max_steps`` steps, and the envs passed to ``act`` (``full_state``) or not.

        Raises ``BadInputError`` if it cannot.
        """
        ...

    def reset(self, seeds: Sequence[int]) -> None: ...

    def act(
        self, obs: dict[str, np.ndarray], envs: Sequence[gym.Env] | None, active: np.ndarray
    ) -> np.ndarray:
        """Actions (B,) int64 for the batch."""
        ...


def _action_count(task: str, action_space: gym.Space) -> int:
    if not isinstance(action_space, gym.spaces.Discrete):
        raise BadInputError(
            f"{task!r} has a {type(action_space).__name__} action space; agents need Discrete"
        )
    return int(action_space.n)


class RandomAgent:
    """Uniform over the env's actions; episode ``s``'s actions come from ``default_rng([seed, s])``.

    Args:
        seed: The agent's own seed.
    """

    name = "random"

    def __init__(self, seed: int = 0):
        self.seed = seed
        self._n = 0
        self._rngs: list[np.random.Generator] = []

    def prepare(self, task, observation_space, action_space, max_steps, full_state) -> None:
        self._n = _action_count(task, action_space)

    def reset(self, seeds: Sequence[int]) -> None:
        self._rngs = [np.random.default_rng([self.seed, int(s)]) for s in seeds]

    def act(self, obs, envs, active) -> np.ndarray:
        return np.array([rng.integers(self._n) for rng in self._rngs], np.int64)


class ExpertAgent:
    """A full-state expert (``collect.experts``), one instance per env; only where the envs are in-process.

    Args:
        expert: Expert name, e.g. ``dp``.
        **params: The expert's parameters.
    """

    def __init__(self, expert: str = "dp", **params):
        self.name, self._params = expert, params
        self._task: str | None = None
        self._experts: list = []
        self._planned = False

    def prepare(self, task, observation_space, action_space, max_steps, full_state) -> None:
        if not full_state:
            raise BadInputError(
                f"the {self.name} expert reads the envs' full state, so it runs with workers=1 only"
            )
        make_expert(self.name, task, **self._params)  # unknown expert or parameter: BadInputError
        if task != self._task:
            self._task, self._experts = task, []

    def reset(self, seeds: Sequence[int]) -> None:
        while len(self._experts) < len(seeds):
            self._experts.append(make_expert(self.name, self._task, **self._params))
        self._planned = False

    def act(self, obs, envs, active) -> np.ndarray:
        if envs is None:
            raise RuntimeError(f"the {self.name} expert needs the envs (workers=1)")
        if not self._planned:
            for expert, env in zip(self._experts, envs, strict=False):
                expert.reset(env)
            self._planned = True
        actions = np.zeros(len(envs), np.int64)
        for i, (expert, env) in enumerate(zip(self._experts, envs, strict=False)):
            if active[i]:
                actions[i] = expert.act(env)
        return actions


def check_policy_features(policy, task: str, observation_space: gym.spaces.Dict) -> None:
    """Check a policy's input features against one env's observation space.

    The policy may read ``observation.grid`` (must match the env's ``image`` shape) and
    ``observation.direction`` (shape (1,)) and nothing else: the env does not give other inputs, and
    ``observation.environment_state`` is privileged. It must output a single ``action``.

    Raises:
        BadInputError: Naming the feature that does not fit.
    """
    config = policy.config
    inputs, outputs = config.input_features or {}, config.output_features or {}
    image = tuple(observation_space["image"].shape)
    what = f"policy {getattr(config, 'type', type(policy).__name__)!r}"
    for key, feature in inputs.items():
        shape = tuple(feature.shape)
        if key == GRID and shape != image:
            raise BadInputError(
                f"{what} reads {GRID} of shape {shape}, but {task!r} gives views of shape {image}: "
                "it was trained for another observation space"
            )
        if key == DIRECTION and shape != (1,):
            raise BadInputError(f"{what} reads {DIRECTION} of shape {shape}; {task!r} gives shape (1,)")
        if key == ENV_STATE:
            raise BadInputError(f"{what} reads the privileged {ENV_STATE}; evaluation gives only the view")
        if key not in (GRID, DIRECTION):
            raise BadInputError(
                f"{what} reads {key!r}, which {task!r} does not give (only {GRID} and {DIRECTION})"
            )
    if GRID not in inputs:
        raise BadInputError(f"{what} does not read {GRID}; it was not trained on MiniGrid views")
    if ACTION not in outputs or tuple(outputs[ACTION].shape) != (1,):
        raise BadInputError(f"{what} must output one discrete {ACTION}; its outputs are {sorted(outputs)}")


class PolicyAgent:
    """A LeRobot policy (``select_action``), batched over the envs, in eval mode, without gradients.

    The batch is ``observation.grid`` (B, 7, 7, 3) uint8, ``observation.direction`` (B, 1) int64,
    ``timestamp`` (B, 1) = step / fps (the config's ``fps``, else the datasets' ``FPS``) and ``task``, the
    envs' missions (B str), which a policy with a mission encoder reads.

    The policy is put in eval mode (call ``policy.train()`` afterwards to go on training it); its
    ``reset()`` runs at the start of every batch of episodes.

    Args:
        policy: A ``PreTrainedPolicy`` whose ``select_action`` keeps per-episode state for a batch.
        name: Shown in results; default the config's ``type``.
    """

    def __init__(self, policy, name: str | None = None):
        self.policy = policy.eval()
        self.name = name or getattr(policy.config, "type", type(policy).__name__)
        self.fps = float(getattr(policy.config, "fps", FPS))
        self._device = next(iter(policy.parameters()), torch.zeros(0)).device
        self._step = 0

    def prepare(self, task, observation_space, action_space, max_steps, full_state) -> None:
        check_policy_features(self.policy, task, observation_space)
        _action_count(task, action_space)
        limit = getattr(self.policy.config, "max_len", None)  # the transformer's positions
        if limit is not None and max_steps > limit:
            raise BadInputError(
                f"{task!r} episodes run up to {max_steps} steps, past the policy's max_len={limit}"
            )

    def reset(self, seeds: Sequence[int]) -> None:
        self.policy.reset()
        self._step = 0

    @torch.no_grad()
    def act(self, obs, envs, active) -> np.ndarray:
        b = obs["image"].shape[0]
        batch = env_step_batch(obs, self._step, self.fps, self._device)
        self._step += 1
        return self.policy.select_action(batch).reshape(b).cpu().numpy().astype(np.int64)


def make_agent(spec: str, seed: int = 0, device: str | None = None) -> Agent:
    """An agent from a command-line name: an expert (``dp``; ``bot`` on BabyAI levels), ``random`` (seeded
    with ``seed``) or a policy folder.

    Raises:
        BadInputError: See :func:`load_policy`.
    """
    if spec in ("dp", "bot"):
        return ExpertAgent(spec)
    if spec == "random":
        return RandomAgent(seed)
    policy = load_policy(spec, device)
    return PolicyAgent(policy, name=f"{policy.config.type} ({spec})")
