"""The ``pomdp_minigrid`` LeRobot env plugin: every task and start through LeRobot's own env factory, its
seeds, its success flag, and ``lerobot-eval`` itself scoring a trained policy exactly as ``pomdp eval``."""

import json
import os
import subprocess
import sys
from pathlib import Path

import gymnasium
import numpy as np
import pytest
import torch
from lerobot.configs.policies import PreTrainedConfig
from lerobot.envs.factory import make_env as lerobot_make_env
from lerobot.envs.factory import make_env_config, make_env_pre_post_processors
from lerobot.envs.utils import env_to_policy_features, preprocess_observation
from lerobot.policies.factory import make_policy, make_pre_post_processors
from lerobot.scripts.lerobot_eval import eval_policy

from collect.collector import CollectRequest, collect
from collect.envs import get_task, make_env, step_limit, task_names
from collect.experts import make_expert
from collect.lerobot_env import ENV_TYPE, GYM_ID, LeRobotMiniGridEnv, PomdpMiniGridEnv, task_max_steps
from eval import cli as eval_cli
from eval.agents import make_agent
from eval.metrics import EvalResult
from eval.rollout import evaluate
from policies.train import TrainConfig, train
from pomdp_datasets.errors import BadInputError
from pomdp_datasets.schema import ACTION, DIRECTION, GRID
from pomdp_datasets.seeds import eval_seeds
from pomdp_datasets.store import LocalStore
from tests.fixtures.policies import TINY, task_features

CASES = [(task, start) for task in task_names() for start in get_task(task).starts]
# Turns, a no-op and a single step forward.
SAFE_ACTIONS = (0, 1, 2, 1, 0, 3)
TASK, START = "memory-s11", "left_room"
EPISODES, BATCH = 6, 3


def full_state(env) -> tuple:
    u = env.unwrapped
    return u.grid.encode().tobytes(), tuple(int(v) for v in u.agent_pos), int(u.agent_dir)


def test_every_task_and_start_runs_in_lerobots_vector_env_as_our_own_env():
    for task, start in CASES:
        config = make_env_config(ENV_TYPE, task=task, start=start, render_mode=None)
        vec = lerobot_make_env(config, n_envs=2)[ENV_TYPE][0]
        ours = make_env(task, start)
        obs, info = vec.reset(seed=[7, 8])
        expected, _ = ours.reset(seed=7)
        assert vec.call("_max_episode_steps") == (step_limit(task, start),) * 2, (task, start)
        assert ours.unwrapped.max_steps <= step_limit(task, start), (task, start)
        assert not info["is_success"].any()
        for action in SAFE_ACTIONS:
            assert np.array_equal(obs["grid"][0], expected["image"]), (task, start)
            assert obs["direction"][0].tolist() == [expected["direction"]], (task, start)
            assert full_state(vec.envs[0]) == full_state(ours), (task, start)
            obs, _, terminated, truncated, info = vec.step(np.full((2, 1), action))
            expected, reward, *ended, _ = ours.step(action)
            # A few tasks can end within these steps (lava ahead, a goal next to the start): as ours does.
            assert (bool(terminated[0]), bool(truncated[0])) == tuple(ended), (task, start)
            ending = info["final_info"] if any(ended) else info  # lerobot's vector env resets at once
            assert bool(ending["is_success"][0]) == (ended[0] and reward > 0), (task, start)
            if any(ended):
                break
        batch = preprocess_observation(obs)
        assert batch[GRID].shape == (2, 7, 7, 3) and batch[DIRECTION].shape == (2, 1)
        vec.close()


def test_features_are_the_datasets_and_the_env_pipeline_restores_integers():
    config = PomdpMiniGridEnv(task="doorkey-8x8")
    dataset = task_features(8)
    described = {key: (f.type, tuple(f.shape)) for key, f in env_to_policy_features(config).items()}
    assert described == {
        key: (dataset[key].type, tuple(dataset[key].shape)) for key in (GRID, DIRECTION, ACTION)
    }
    env = LeRobotMiniGridEnv("doorkey-8x8")
    obs, _ = env.reset(seed=1)
    assert env.observation_space.contains(obs)
    preprocessor, _ = config.get_env_processors()
    batch = preprocessor(preprocess_observation({k: v[None] for k, v in obs.items()}))
    assert batch[GRID].dtype == torch.uint8 and torch.equal(batch[GRID][0], torch.from_numpy(obs["grid"]))
    assert batch[DIRECTION].dtype == torch.int64 and batch[DIRECTION].tolist() == [obs["direction"].tolist()]


@pytest.mark.parametrize(("task", "start"), [("memory-s7", "left_room"), ("doorkey-8x8", "default")])
def test_is_success_is_set_on_the_step_that_succeeds_only(task, start):
    env = gymnasium.make(GYM_ID, task=task, start=start, max_episode_steps=task_max_steps(task, start))
    _, info = env.reset(seed=3)
    flags = [info["is_success"]]
    expert = make_expert("dp", task)
    expert.reset(env)
    terminated = truncated = False
    while not (terminated or truncated):
        _, reward, terminated, truncated, info = env.step(np.array([expert.act(env)]))
        flags.append(info["is_success"])
    assert terminated and reward > 0
    assert flags == [False] * (len(flags) - 1) + [True]


def test_reset_seeds_pass_through_unless_pomdp_eval_seed_maps_them_to_pomdp_evals():
    ours = make_env("memory-s11", "aisle")
    plain, mapped = (
        LeRobotMiniGridEnv("memory-s11", "aisle"),
        LeRobotMiniGridEnv("memory-s11", "aisle", pomdp_eval_seed=4),
    )
    for index, seed in enumerate(eval_seeds(4, 3)):
        plain.reset(seed=index)
        ours.reset(seed=index)
        assert full_state(plain) == full_state(ours)
        mapped.reset(seed=index)
        ours.reset(seed=seed)
        assert full_state(mapped) == full_state(ours)
    with pytest.raises(BadInputError, match="bad reset seed 10000000; with pomdp_eval_seed it is an episode"):
        mapped.reset(seed=10_000_000)


@pytest.mark.parametrize(
    ("fields", "message"),
    [
        ({"task": "memory-s99"}, "unknown env 'memory-s99'; nearest valid: memory-s9"),
        ({"task": "doorkey-8x8", "start": "aisle"}, "does not have start 'aisle'; valid choices: default"),
        ({"start": "corner"}, "unknown start 'corner'"),
        ({"episode_length": 0}, "bad --env.episode_length 0"),
        ({"pomdp_eval_seed": -1}, "bad --env.pomdp_eval_seed -1"),
        ({"render_mode": "human"}, "unknown --env.render_mode 'human'; valid choices: rgb_array, None"),
    ],
    ids=["task", "start-of-task", "start", "episode-length", "eval-seed", "render-mode"],
)
def test_bad_config_names_the_value_and_the_choices(fields, message):
    with pytest.raises(BadInputError, match=message):
        PomdpMiniGridEnv(**fields)


@pytest.fixture(scope="module")
def trained_policy(tmp_path_factory) -> Path:
    """A tiny single-step policy trained on 20 DP episodes of Memory S11 from the start room: it walks to
    the split every time and guesses there (about half of the episodes succeed)."""
    root = tmp_path_factory.mktemp("lerobot-env")
    store = LocalStore(root / "store")
    collect(CollectRequest(env=TASK, start=START, episodes=20, seed=0), store, progress=False)
    config = TrainConfig(
        policy="single",
        dataset=f"{TASK}-dp-{START}@r1",
        epochs=10,
        batch_size=16,
        lr=3e-3,
        belief_weight=0.0,
        eval_every=0,
        save_every=0,
        out=str(root / "run"),
        policy_overrides=dict(TINY),
    )
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        return train(config, store, progress=False).final
    finally:
        torch.set_num_threads(threads)


def test_lerobots_eval_policy_scores_each_seed_as_pomdps_evaluate(trained_policy):
    """lerobot-eval's loop (in this process) on its seeds 1000.. against ``evaluate`` on the same seeds."""
    env_config = PomdpMiniGridEnv(task=TASK, start=START, render_mode=None)
    policy_config = PreTrainedConfig.from_pretrained(trained_policy)
    policy_config.pretrained_path = trained_policy
    policy = make_policy(policy_config, env_cfg=env_config)
    preprocessor, postprocessor = make_pre_post_processors(policy_config, pretrained_path=str(trained_policy))
    env_preprocessor, env_postprocessor = make_env_pre_post_processors(env_config, policy_config)
    vec = lerobot_make_env(env_config, n_envs=BATCH)[ENV_TYPE][0]
    info = eval_policy(
        vec,
        policy,
        env_preprocessor,
        env_postprocessor,
        preprocessor,
        postprocessor,
        n_episodes=EPISODES,
        start_seed=1000,
    )
    vec.close()
    ours = evaluate(make_agent(str(trained_policy)), TASK, START, seeds=range(1000, 1000 + EPISODES))
    episodes = info["per_episode"]
    assert [e["seed"] for e in episodes] == [r.seed for r in ours.records]
    assert [e["success"] for e in episodes] == [r.success for r in ours.records]
    assert [e["sum_reward"] for e in episodes] == pytest.approx([r.reward for r in ours.records])
    assert info["aggregated"]["pc_success"] == pytest.approx(100 * ours.success_rate)


def test_lerobot_eval_command_scores_pomdp_evals_episodes_alike(trained_policy, tmp_path):
    """The real ``lerobot-eval`` with ``--env.pomdp_eval_seed=4 --seed=0`` runs ``pomdp eval --seed 4``'s
    episodes: the same success per episode, the same rewards."""
    command = [
        str(Path(sys.executable).parent / "lerobot-eval"),
        "--discover_packages_path=policies",
        "--env.discover_packages_path=collect.lerobot_env",
        f"--env.type={ENV_TYPE}",
        f"--env.task={TASK}",
        f"--env.start={START}",
        "--env.pomdp_eval_seed=4",
        "--seed=0",
        f"--policy.path={trained_policy}",
        "--policy.device=cpu",
        f"--eval.n_episodes={EPISODES}",
        f"--eval.batch_size={BATCH}",
        "--eval.use_async_envs=false",
        f"--output_dir={tmp_path / 'lerobot'}",
    ]
    environ = {**os.environ, "HF_HUB_OFFLINE": "1", "OMP_NUM_THREADS": "1"}
    done = subprocess.run(command, capture_output=True, text=True, env=environ, timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    lerobot = json.loads((tmp_path / "lerobot" / "eval_info.json").read_text())
    metrics = lerobot["per_task"][0]["metrics"]

    out = tmp_path / "pomdp.json"
    argv = ["--policy", str(trained_policy), "--env", TASK, "--start", START, "--episodes", str(EPISODES)]
    assert eval_cli.main([*argv, "--seed", "4", "--quiet", "--json", str(out)]) == 0
    ours = EvalResult.from_dict(json.loads(out.read_text()))
    assert metrics["successes"] == [r.success for r in ours.records]
    assert metrics["sum_rewards"] == pytest.approx([r.reward for r in ours.records])
    assert lerobot["overall"]["pc_success"] == pytest.approx(100 * ours.success_rate)
    assert lerobot["overall"]["n_episodes"] == EPISODES
