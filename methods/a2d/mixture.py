"""A2D's mixture rollouts: the learner acting in the real env, the a2d expert looking first or cutting in.

Warrington et al.'s ``pi_beta = beta * expert + (1 - beta) * learner``, for the learned reward's update:
the learner's returns are measured on the states the expert leads it to. Here ``beta`` is 1 while the
expert looks (then it hands over, as the chooser decides) and ``beta`` (often 0) after.
"""

from collections.abc import Sequence

import numpy as np
import torch

from collect.experts.base import make_expert
from collect.experts.learnable_env import Trajectory
from policies.common.batch import env_step_batch
from pomdp_datasets.errors import BadInputError
from pomdp_datasets.schema import FPS


class LearnerRollouts:
    """An ``eval.agents`` agent that records the learner's information-state trajectories.

    Each env slot has an ``a2d`` expert that follows the episode (``observe``). With ``handover`` the
    expert acts while it looks and the learner from the handover on (with chance ``beta`` per step the
    expert still acts); without it the learner acts throughout. The learner sees every observation either
    way, so its memory holds what the look showed. Pass :meth:`observe` as the rollout's ``observer``.

    Args:
        policy: The learner (a ``PomdpPolicy``).
        task: Task name.
        expert_params: Parameters of the ``a2d`` expert (its reward, look, temperature).
        handover: Let the expert look first.
        beta: Per-step chance that the expert acts after the handover.
        sample: Sample the learner's actions from its softmax (else greedy).
        seed: Seed of the learner's draws and of ``beta``.
    """

    def __init__(
        self,
        policy,
        task: str,
        expert_params: dict,
        handover: bool,
        beta: float = 0.0,
        sample: bool = False,
        seed: int = 0,
    ):
        self.policy = policy.eval()
        self.name = f"a2d-rollouts({getattr(policy.config, 'type', 'policy')})"
        self.task, self.expert_params = task, expert_params
        self.handover, self.beta, self.sample = handover, beta, sample
        self.fps = float(getattr(policy.config, "fps", FPS))
        self._device = next(iter(policy.parameters()), torch.zeros(0)).device
        self._generator = torch.Generator(device=self._device).manual_seed(seed)
        self._rng = np.random.default_rng(seed)
        self._experts: list = []
        self.states: list[list[int]] = []  # information states of every episode so far, in seed order
        self._batch: list[list[int]] = []
        self._fresh = False

    def trajectories(self, records: Sequence, wrong_reward: float) -> list[Trajectory]:
        """The episodes so far as learner trajectories, given the rollout's ``EpisodeRecord``s (seed order).

        Raises:
            RuntimeError: A record whose length does not match the states recorded for it.
        """
        out = []
        for states, record in zip(self.states, records, strict=True):
            if len(states) != record.length + 1:
                raise RuntimeError(f"recorded {len(states)} states for an episode of {record.length} steps")
            end = (record.reward, record.success, record.wrong, wrong_reward)
            out.append(Trajectory.from_outcome(states, *end))
        return out

    def prepare(self, task, observation_space, action_space, max_steps, full_state) -> None:
        if not full_state:
            raise BadInputError("a2d rollouts read the envs' full state: workers=1 only")

    def reset(self, seeds: Sequence[int]) -> None:
        self.policy.reset()
        self._step = 0
        while len(self._experts) < len(seeds):
            self._experts.append(make_expert("a2d", self.task, **self.expert_params))
        self._batch = [[] for _ in seeds]
        self.states.extend(self._batch)
        self._fresh = True

    def observe(self, envs, stepped: np.ndarray) -> None:
        for i, env in enumerate(envs):
            if self._fresh:
                self._experts[i].reset(env)
                self._batch[i].append(self._experts[i].tracker.state)
            elif stepped[i]:
                self._batch[i].append(self._experts[i].observe(env))
        self._fresh = False

    @torch.no_grad()
    def act(self, obs, envs, active) -> np.ndarray:
        b = obs["image"].shape[0]
        batch = env_step_batch(obs, self._step, self.fps, self._device)
        self._step += 1
        logits = self.policy.select_action_logits(batch)  # (B, 7)
        if self.sample:
            actions = torch.multinomial(logits.softmax(-1), 1, generator=self._generator).view(b)
        else:
            actions = logits.argmax(-1)
        actions = actions.cpu().numpy().astype(np.int64)
        for i, env in enumerate(envs):
            if not active[i]:
                continue
            expert = self._experts[i]
            if self.handover and expert.looking:
                action = expert.act(env)
                if expert.looking:  # it looked; after a handover the learner acts from this very step
                    actions[i] = action
                    continue
            if self.beta > 0 and self._rng.random() < self.beta:
                actions[i] = expert.act(env)
        return actions
