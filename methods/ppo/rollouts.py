"""Rollout storage of PPO and GAIL: the vector envs' frame stacks, one rollout's buffers, and its returns.

Vector envs reset in the same step (``AutoresetMode.SAME_STEP``): the observation returned with
``done`` is the next episode's first, so the frame stack is masked with ``(1 - done)`` before it is
pushed, and GAE reads ``dones[t + 1]`` as CleanRL does. Truncation is treated as termination (as CleanRL).
"""

from typing import TYPE_CHECKING

import numpy as np
import torch
from gymnasium.vector import SyncVectorEnv
from torch import Tensor

from methods.ppo.update import gae
from policies.common.batch import VIEW_SHAPE

if TYPE_CHECKING:
    from methods.ppo.ppo import ActorCritic, Args


class FrameStack:
    """The last ``k`` views of each env, oldest first; an env's frames are cleared when its episode ends.

    The layout is :class:`~policies.common.history.FrameBuffer`'s (absent frames lead and are flagged),
    so the actor reads the stacks exactly as ``FramestackPolicy.select_action`` would.
    """

    def __init__(self, num_envs: int, k: int):
        self.grid = torch.zeros(num_envs, k, *VIEW_SHAPE, dtype=torch.uint8)  # (N, K, 7, 7, 3)
        self.direction = torch.zeros(num_envs, k, dtype=torch.long)  # (N, K)
        self.valid = torch.zeros(num_envs, k, dtype=torch.bool)  # (N, K)

    def push(self, image: np.ndarray, direction: np.ndarray, done: Tensor | None = None) -> dict[str, Tensor]:
        """Append each env's new view; where ``done`` (N,) is 1 the view starts a new episode."""
        if done is not None:
            keep = 1 - done.long()  # (N,): (1 - done) masking of the previous episode's frames
            self.grid *= keep.view(-1, 1, 1, 1, 1).to(torch.uint8)
            self.direction *= keep.view(-1, 1)
            self.valid &= keep.view(-1, 1).bool()
        self.grid = torch.cat([self.grid[:, 1:], torch.as_tensor(image, dtype=torch.uint8)[:, None]], 1)
        self.direction = torch.cat([self.direction[:, 1:], torch.as_tensor(direction).long()[:, None]], 1)
        self.valid = torch.cat([self.valid[:, 1:], self.valid.new_ones(self.valid.shape[0], 1)], 1)
        return {"grid": self.grid, "direction": self.direction, "valid": self.valid}


class Rollouts:
    """The vector envs' running episodes, and the buffers of one rollout of ``t_len`` steps per env.

    Attributes:
        obs: (T, N, k, ...) frame stacks the actions were chosen from (``grid``, ``direction``, ``valid``).
        actions, logprobs, values, rewards: (T, N) per step; ``rewards`` are the env's.
        dones: (T, N), 1 where the step's observation began a new episode.
        next_obs, next_done: The stacks and done flags after the last step (for bootstrapping).
        steps: Env steps taken so far, all envs together.
    """

    def __init__(self, envs, t_len: int, k: int, seeds: list[int]):
        n = envs.num_envs
        self.envs, self.t_len, self.steps = envs, t_len, 0
        self.obs = {
            "grid": torch.zeros(t_len, n, k, *VIEW_SHAPE, dtype=torch.uint8),
            "direction": torch.zeros(t_len, n, k, dtype=torch.long),
            "valid": torch.zeros(t_len, n, k, dtype=torch.bool),
        }
        self.actions, self.logprobs, self.rewards, self.dones, self.values = (
            torch.zeros(t_len, n) for _ in range(5)
        )
        self.stack = FrameStack(n, k)
        obs, _ = envs.reset(seed=seeds)
        self.next_obs = self.stack.push(obs["image"], obs["direction"])
        self.next_done = torch.zeros(n)
        self._return, self._length = np.zeros(n), np.zeros(n, np.int64)

    def collect(self, agent: "ActorCritic") -> list[tuple[float, int, bool]]:
        """Step every env ``t_len`` times with ``agent``; returns (return, length, success) of each episode
        that ended."""
        n, finished = self.envs.num_envs, []
        for step in range(self.t_len):
            self.steps += n
            for key in self.obs:
                self.obs[key][step] = self.next_obs[key]
            self.dones[step] = self.next_done
            with torch.no_grad():
                action, logprob, _, value = agent.get_action_and_value(self.next_obs)
            self.values[step], self.actions[step], self.logprobs[step] = value, action, logprob

            obs, reward, terminated, truncated, _ = self.envs.step(action.numpy())
            done = np.logical_or(terminated, truncated)
            self._return += reward
            self._length += 1
            for i in np.flatnonzero(done):
                success = bool(terminated[i] and reward[i] > 0)
                finished.append((self._return[i], int(self._length[i]), success))
            self._return[done], self._length[done] = 0.0, 0
            self.rewards[step] = torch.as_tensor(reward, dtype=torch.float32)
            self.next_done = torch.as_tensor(done, dtype=torch.float32)
            self.next_obs = self.stack.push(obs["image"], obs["direction"], self.next_done)
        return finished

    def flat(self) -> dict:
        """The rollout flattened to (T * N, ...): ``obs``, ``actions``, ``logprobs``, ``values``; add
        ``advantages`` and ``returns`` for :func:`~methods.ppo.update.ppo_update`."""
        return {
            "obs": {key: value.flatten(0, 1) for key, value in self.obs.items()},
            "actions": self.actions.flatten().long(),
            "logprobs": self.logprobs.flatten(),
            "values": self.values.flatten(),
        }


def start_rollouts(envs: SyncVectorEnv, args: "Args", k: int, rng: np.random.Generator) -> Rollouts:
    """The envs reset on seeds drawn from ``rng``, with ``k``-frame stacks."""
    return Rollouts(envs, args.num_steps, k, [int(s) for s in rng.integers(0, 2**31, args.num_envs)])


def returns_to_go(
    agent: "ActorCritic", rollouts: Rollouts, rewards: Tensor, args: "Args"
) -> tuple[Tensor, Tensor]:
    """GAE ``advantages`` and ``returns`` of the last rollout under ``rewards`` (T, N), flattened."""
    with torch.no_grad():
        next_value = agent.get_value(rollouts.next_obs)
        advantages, returns = gae(
            rewards, rollouts.values, rollouts.dones, next_value, rollouts.next_done, args
        )
    return advantages.flatten(), returns.flatten()
