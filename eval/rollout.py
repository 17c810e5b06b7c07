"""Vectorized, deterministic rollouts of an agent: ``evaluate`` and the env shard it steps.

Lockstep batches. Episodes run in batches of ``batch_size``: the batch's envs reset together, each with
its own seed, and the agent is reset once for the whole batch (as a LeRobot policy's ``reset()`` clears
every env's state at once). An env that finishes is *parked*: it is not stepped again, keeps its last
observation, and the agent's action for it is ignored, until every episode of the batch has ended; then
the next batch starts. No env ever auto-resets, so nothing of a next episode can leak into a finished one.

Envs live in shards (:class:`EnvShard`, a gymnasium env holding several MiniGrid envs) inside a gymnasium
vector env: ``SyncVectorEnv`` of one shard for ``workers=1``, ``AsyncVectorEnv`` of ``workers`` shards
(one process each) otherwise. A shard steps its envs in one call, so ``workers`` processes serve any
batch size (gymnasium's own vector envs give each env a process of its own).

Determinism. Episode ``i`` resets with ``seeds[i]`` whatever the batch or worker count, and agents act on
each env from that env's own history (the random agent draws from a stream of its episode seed), so the
same seeds give the same records for ``workers=1``, ``workers=2`` and ``batch_size=1`` alike.

Eval seeds: :func:`eval_seeds` (``SeedSequence([seed, 1])``), a stream distinct from the collection seeds
of ``collect.collector.episode_seeds`` (``SeedSequence(seed)``) for every root seed.
"""

import functools
import math
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AsyncVectorEnv, AutoresetMode, SyncVectorEnv, VectorEnv

from collect.envs import check_start, get_task, make_env, step_limit
from eval.metrics import EpisodeRecord, EvalResult, study_reward
from pomdp_datasets.errors import BadInputError, check_whole
from pomdp_datasets.limits import check_episodes, check_seed
from pomdp_datasets.processes import WatchedCall, worker_context
from pomdp_datasets.progress import bar as progress_bar
from pomdp_datasets.ray_session import check_ray
from pomdp_datasets.seeds import eval_seeds

if TYPE_CHECKING:
    from eval.agents import Agent

ENVS_PER_WORKER = 16  # default batch size per worker process
MAX_SEED = 2**32 - 1
# Shard info keys, one value per env of the shard.
INFO_KEYS = ("length", "max_steps", "done", "success", "saw_cue", "wrong")

# Called after a batch's reset and after each step with the envs (workers=1 only) and which envs just
# produced a new observation.
Observer = Callable[[Sequence[gym.Env], np.ndarray], None]


def cue_cell(env) -> tuple[int, int]:
    """Where MiniGrid's MemoryEnv puts the cue object: west end of the start room, above the corridor."""
    return 1, env.height // 2 - 1


class EnvShard(gym.Env):
    """Several envs of one task and start, stepped together; finished envs stay parked until reset.

    ``reset(options={"seeds": [...]})`` takes the seeds of the whole vector env's batch (``None`` = leave
    that slot idle) and uses the slice of this shard, ``seeds[index * size : (index + 1) * size]``. The
    observation stacks the envs' ``image`` (size, 7, 7, 3) and ``direction`` (size,). The shard's own
    reward is 0 and it never terminates (the vector env must not reset it); each env's progress is in
    ``info``: ``length``, ``max_steps`` (the episode's own limit: a BabyAI level sets it at reset), ``done``,
    ``success``, and for Memory ``saw_cue`` and ``wrong`` (else False),
    arrays of ``size``, and ``mission``, each env's MiniGrid mission string (an object array: a string
    has no gymnasium space that batches, and ``rollout`` hands it to the agent as ``obs["mission"]``).

    Args:
        task: Task name.
        start: Named start.
        size: Envs in this shard.
        index: This shard's place among the vector env's shards.
        render_mode: Passed to every env.
    """

    metadata = {"render_modes": ["rgb_array"], "autoreset_mode": AutoresetMode.DISABLED}

    def __init__(self, task: str, start: str, size: int, index: int = 0, render_mode: str | None = None):
        self.envs = [make_env(task, start, render_mode=render_mode) for _ in range(size)]
        self.size, self.index, self.render_mode = size, index, render_mode
        self.memory = get_task(task).family == "memory"
        image = self.envs[0].observation_space["image"]
        self.observation_space = spaces.Dict(
            {
                "image": spaces.Box(0, 255, (size, *image.shape), np.uint8),
                "direction": spaces.Box(0, 3, (size,), np.int64),
            }
        )
        self.action_space = spaces.MultiDiscrete(np.full(size, self.envs[0].action_space.n))
        self._image = np.zeros(self.observation_space["image"].shape, np.uint8)
        self._direction = np.zeros(size, np.int64)
        self._state = {key: np.zeros(size, bool) for key in INFO_KEYS}
        self._state["length"] = np.zeros(size, np.int64)
        self._state["max_steps"] = np.zeros(size, np.int64)
        self._cue_codes: list[np.ndarray | None] = [None] * size
        self._mission = np.full(size, "", dtype=object)

    def _observe(self, i: int, obs: dict, acted_on: bool) -> None:
        self._image[i], self._direction[i] = obs["image"], obs["direction"]
        code = self._cue_codes[i]
        if acted_on and code is not None and not self._state["saw_cue"][i]:
            # Visible = inside the view and not occluded: the view shows the cue's own encoding there
            # (an occluded cell encodes as unseen).
            u = self.envs[i].unwrapped
            view = u.relative_coords(*cue_cell(u))
            self._state["saw_cue"][i] = view is not None and np.array_equal(obs["image"][view], code)

    def _info(self) -> dict[str, np.ndarray]:
        return {**{key: value.copy() for key, value in self._state.items()}, "mission": self._mission.copy()}

    def _obs(self) -> dict[str, np.ndarray]:
        return {"image": self._image.copy(), "direction": self._direction.copy()}

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        seeds = list((options or {}).get("seeds", []))[self.index * self.size : (self.index + 1) * self.size]
        seeds += [None] * (self.size - len(seeds))
        for value in self._state.values():
            value[:] = 0
        self._image[:], self._direction[:], self._mission[:] = 0, 0, ""
        for i, (env, env_seed) in enumerate(zip(self.envs, seeds, strict=True)):
            if env_seed is None:
                self._state["done"][i] = True
                continue
            obs, _ = env.reset(seed=int(env_seed))
            self._mission[i] = obs["mission"]
            self._state["max_steps"][i] = env.unwrapped.max_steps
            if self.memory:
                cue = env.unwrapped.grid.get(*cue_cell(env.unwrapped))
                if cue is None:
                    raise RuntimeError(f"no cue object at {cue_cell(env.unwrapped)} in {env.spec.id}")
                self._cue_codes[i] = np.array(cue.encode(), np.uint8)
            self._observe(i, obs, acted_on=True)
        return self._obs(), self._info()

    def step(self, action):
        state = self._state
        for i, env in enumerate(self.envs):
            if state["done"][i]:
                continue
            obs, reward, terminated, truncated, _ = env.step(int(action[i]))
            state["length"][i] += 1
            done = terminated or truncated
            if terminated:
                state["success"][i] = reward > 0
                if self.memory:
                    u = env.unwrapped
                    state["wrong"][i] = tuple(int(v) for v in u.agent_pos) == tuple(u.failure_pos)
            state["done"][i] = done
            self._observe(i, obs, acted_on=not done)
        return self._obs(), 0.0, False, False, self._info()

    def close(self) -> None:
        for env in self.envs:
            env.close()


def make_vector_env(
    task: str, start: str, batch_size: int, workers: int = 1, render_mode: str | None = None
) -> VectorEnv:
    """A vector env of ``workers`` shards holding at least ``batch_size`` envs in all.

    ``workers=1``: a ``SyncVectorEnv`` of one shard in this process (agents may read the envs' full
    state). More: an ``AsyncVectorEnv``, one shard per worker process, started by the rule of
    :func:`~pomdp_datasets.processes.worker_context` (forked only while this process is single-threaded).
    """
    size = math.ceil(batch_size / workers)
    fns = [functools.partial(EnvShard, task, start, size, j, render_mode) for j in range(workers)]
    if workers == 1:
        return SyncVectorEnv(fns, autoreset_mode=AutoresetMode.DISABLED)
    context = worker_context().get_start_method()
    watched = [WatchedCall(fn) for fn in fns]
    return AsyncVectorEnv(watched, context=context, autoreset_mode=AutoresetMode.DISABLED)


def _flat(x: np.ndarray, batch: int) -> np.ndarray:
    """(workers, size, ...) -> (batch, ...): the first ``batch`` envs, in slot order."""
    return x.reshape(-1, *x.shape[2:])[:batch]


def rollout(
    agent: "Agent",
    task: str,
    start: str,
    seeds: Sequence[int],
    workers: int = 1,
    batch_size: int | None = None,
    render_mode: str | None = None,
    observer: Observer | None = None,
    on_finished: Callable[[int], object] | None = None,
) -> list[EpisodeRecord]:
    """Run one episode per seed in lockstep batches (see the module docstring); inputs are not checked.

    Args:
        agent: The agent, already ``prepare``d for this task.
        task: Task name.
        start: Named start.
        seeds: Reset seeds, one episode each.
        workers: Processes; 1 steps the envs here and lets the agent read them.
        batch_size: Envs per batch; default ``min(len(seeds), 16 * workers)``.
        render_mode: Passed to the envs (``"rgb_array"`` for an observer that renders).
        observer: Called after each reset and step (``workers=1`` only).
        on_finished: Called with how many episodes have just ended, after each reset and step (a
            progress bar's ``update``).

    Returns:
        One record per seed, in seed order.
    """
    if observer is not None and workers != 1:
        raise ValueError("an observer needs the envs in this process: workers=1")
    seeds = [int(s) for s in seeds]
    finished = on_finished or (lambda count: None)
    batch = min(len(seeds), batch_size or ENVS_PER_WORKER * workers)
    vec = make_vector_env(task, start, batch, workers, render_mode)
    records: list[EpisodeRecord] = []
    try:
        memory = get_task(task).family == "memory"
        for first in range(0, len(seeds), batch):
            chunk = seeds[first : first + batch]
            info = _run_batch(vec, agent, chunk, observer, finished)
            records.extend(_records(chunk, info, memory))
    except BaseException:
        # An interrupt may have cut a worker's reply short on its pipe: waiting for it would hang.
        vec.close(terminate=True)
        raise
    vec.close()
    return records


def _run_batch(
    vec: VectorEnv, agent: "Agent", chunk: list[int], observer: Observer | None, finished: Callable
) -> dict[str, np.ndarray]:
    """One lockstep batch, reset with ``chunk``'s seeds and stepped until all its episodes have ended;
    returns the :data:`INFO_KEYS` of its ``len(chunk)`` envs."""
    envs = [env for shard in vec.envs for env in shard.envs] if isinstance(vec, SyncVectorEnv) else None
    slots = vec.num_envs * vec.single_observation_space["direction"].shape[0]
    n = len(chunk)
    obs, info = vec.reset(options={"seeds": chunk})
    agent.reset(chunk)
    done = _flat(info["done"], n)
    finished(int(done.sum()))
    if observer is not None:
        observer(envs[:n], ~done)
    while not done.all():
        view = {key: _flat(value, n) for key, value in obs.items()}
        view["mission"] = _flat(info["mission"], n)  # what a mission-reading policy's task is
        actions = np.zeros(slots, np.int64)
        actions[:n] = agent.act(view, envs[:n] if envs is not None else None, ~done)
        obs, _, _, _, info = vec.step(actions.reshape(vec.action_space.shape))
        stepped = ~done
        done = _flat(info["done"], n)
        finished(int((done & stepped).sum()))
        if observer is not None:
            observer(envs[:n], stepped)
    return {key: _flat(info[key], n) for key in INFO_KEYS}


def _records(seeds: Sequence[int], info: dict[str, np.ndarray], memory: bool):
    for i, seed in enumerate(seeds):
        length, success = int(info["length"][i]), bool(info["success"][i])
        max_steps = int(info["max_steps"][i])
        yield EpisodeRecord(
            seed=seed,
            length=length,
            success=success,
            reward=study_reward(length, max_steps, success),
            max_steps=max_steps,
            saw_cue=bool(info["saw_cue"][i]) if memory else None,
            wrong=bool(info["wrong"][i]) if memory else None,
        )


@functools.cache
def _probe(task: str, start: str) -> gym.Env:
    return make_env(task, start)


@functools.cache
def _max_steps(task: str, start: str) -> int:
    return step_limit(task, start)


def _check_count(name: str, value: int | None, allow_none: bool = False) -> None:
    if value is None and allow_none:
        return
    check_whole(name, value, 1)


def resolve_seeds(episodes: int, seed: int, seeds: Sequence[int] | None) -> list[int]:
    """The reset seeds an evaluation uses: ``seeds`` as given, else ``eval_seeds(seed, episodes)``.

    Raises:
        BadInputError: A count below 1, a negative or non-integer seed, or an empty ``seeds``.
    """
    if seeds is not None:
        seeds = list(seeds)
        if not seeds:
            raise BadInputError("seeds is empty; give at least one reset seed")
        for s in seeds:
            if not isinstance(s, int | np.integer) or isinstance(s, bool) or not 0 <= s <= MAX_SEED:
                raise BadInputError(f"bad reset seed {s!r}; seeds must be whole numbers in 0..{MAX_SEED}")
        return [int(s) for s in seeds]
    check_episodes("episodes", episodes)
    check_seed("seed", seed)
    return eval_seeds(seed, episodes)


def _run_episodes(agent, task, start, seeds, workers, batch_size, ray, on_finished) -> list[EpisodeRecord]:
    """:func:`rollout` here, or as Ray tasks on ``ray``."""
    if ray is None:
        return rollout(
            agent, task, start, seeds, workers=workers, batch_size=batch_size, on_finished=on_finished
        )
    from eval.ray_rollouts import ray_rollout  # Ray: only when asked for

    return ray_rollout(agent, task, start, seeds, ray, workers, batch_size, on_finished)


def evaluate(
    agent: "Agent",
    task: str,
    start: str = "default",
    episodes: int = 100,
    seed: int = 0,
    seeds: Sequence[int] | None = None,
    workers: int = 1,
    batch_size: int | None = None,
    progress: bool = False,
    ray: str | None = None,
) -> EvalResult:
    """Evaluate ``agent`` on ``task`` from ``start``.

    Args:
        agent: An agent from :mod:`eval.agents` (policy, ``dp`` expert, random).
        task: Task name, e.g. ``memory-s11``.
        start: Named start of the task.
        episodes: Episodes to run on :func:`eval_seeds` of ``seed``; ignored when ``seeds`` is given.
        seed: Root seed of the eval seeds; ignored when ``seeds`` is given.
        seeds: Explicit reset seeds (e.g. a dataset's own, to measure overfitting), one episode each.
        workers: Env processes; the ``dp`` expert needs 1 (it reads the envs' full state).
        batch_size: Envs stepped together (and batched through the policy); default
            ``min(episodes, 16 * workers)``. Results do not depend on it.
        progress: Show a bar of the episodes finished on stderr.
        ray: Run the episodes as Ray tasks on the cluster at this address, or on a Ray of ``workers``
            CPUs started here for :data:`~pomdp_datasets.ray_session.LOCAL` (:mod:`eval.ray_rollouts`):
            the same records. Each task steps its envs itself, so the ``dp`` expert runs there too.

    Returns:
        The :class:`EvalResult`.

    Raises:
        BadInputError: Unknown task or start, a bad count or seed, or an agent that cannot act here (a
            policy for another observation space or with a ``max_len`` below the env's ``max_steps``, the
            ``dp`` expert with ``workers > 1``).
    """
    get_task(task)
    check_start(task, start)
    _check_count("workers", workers)
    _check_count("batch_size", batch_size, allow_none=True)
    run_seeds = resolve_seeds(episodes, seed, seeds)
    check_ray(ray)
    probe = _probe(task, start)
    full_state = workers == 1 or ray is not None
    agent.prepare(task, probe.observation_space, probe.action_space, _max_steps(task, start), full_state)
    with progress_bar(len(run_seeds), "ep", f"eval {agent.name} {task} {start}", progress) as bar:
        records = _run_episodes(agent, task, start, run_seeds, workers, batch_size, ray, bar.update)
    return EvalResult.from_records(
        records,
        agent=agent.name,
        task=task,
        start=start,
        seed=None if seeds is not None else seed,
        max_steps=_max_steps(task, start),
    )
