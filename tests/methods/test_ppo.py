"""PPO: a short run on memory-s7, learning a trivial env, frame-stack reset masking, the ``pomdp ppo`` CLI."""

import json

import gymnasium as gym
import numpy as np
import pytest
import torch
from lerobot.policies.factory import get_policy_class

import pomdp_cli
from methods.ppo import ActorCritic, Args, FrameStack, main
from methods.ppo.ppo import LOG_FIELDS, fresh_actor
from pomdp_datasets.errors import BadInputError
from pomdp_datasets.schema import DIRECTION, GRID
from tests.fixtures.policies import TINY

RIGHT_ACTION = 2
ONE_ACTION_ID = "PomdpILTest/OneRightAction-v0"


class OneRightAction(gym.Env):
    """MiniGrid-shaped observations (random views); reward 1 for action 2, 0 otherwise; 8 steps."""

    metadata = {"render_modes": []}
    length = 8

    def __init__(self):
        self.observation_space = gym.spaces.Dict(
            {"image": gym.spaces.Box(0, 2, (7, 7, 3), np.uint8), "direction": gym.spaces.Discrete(4)}
        )
        self.action_space = gym.spaces.Discrete(7)

    def _obs(self) -> dict:
        return {
            "image": self.np_random.integers(0, 3, (7, 7, 3), dtype=np.uint8),
            "direction": int(self.np_random.integers(4)),
        }

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t = 0
        return self._obs(), {}

    def step(self, action):
        self.t += 1
        return self._obs(), float(action == RIGHT_ACTION), False, self.t >= self.length, {}


if ONE_ACTION_ID not in gym.registry:
    gym.register(ONE_ACTION_ID, entry_point=OneRightAction)


def tiny_args(tmp_path, **overrides) -> Args:
    fields = {
        "num_envs": 4,
        "num_steps": 64,
        "num_minibatches": 2,
        "update_epochs": 2,
        "policy_overrides": dict(TINY),
        "eval_episodes": 0,
        "quiet": True,
        "out": str(tmp_path / "run"),
    }
    return Args(**{**fields, **overrides})


def test_main_runs_on_memory_s7_and_saves_a_loadable_policy(tmp_path):
    result = main(
        tiny_args(tmp_path, env="memory-s7", start="midpoint", total_timesteps=512, eval_episodes=2)
    )
    run = tmp_path / "run"
    rows = [json.loads(line) for line in (run / "log.jsonl").read_text().splitlines()]
    assert [r["env_steps"] for r in rows] == [256, 512]
    assert set(rows[0]) == set(LOG_FIELDS)
    assert all(np.isfinite(r["value_loss"]) and np.isfinite(r["approx_kl"]) for r in rows)
    assert (run / "log.csv").read_text().splitlines()[0] == ",".join(LOG_FIELDS)
    assert result["eval"]["episodes"] == 2
    policy = get_policy_class("pomdp_framestack").from_pretrained(run / "policy")
    assert policy.config.feature_dim == TINY["feature_dim"]
    assert set(torch.load(run / "critic.pt")) == {"value", "critic", "critic_encoder"}


def test_ppo_learns_the_one_right_action(tmp_path):
    main(
        tiny_args(
            tmp_path,
            env=ONE_ACTION_ID,
            total_timesteps=4 * 64 * 20,
            learning_rate=3e-3,
            critic="shared",
            seed=1,
        )
    )
    rows = [json.loads(line) for line in (tmp_path / "run" / "log.jsonl").read_text().splitlines()]
    first, last = rows[0]["mean_return"], np.mean([r["mean_return"] for r in rows[-3:]])
    # Uniform over 7 actions earns 8/7 per episode; the optimum is 8.
    assert first < 2.5
    assert last > 6.0, [r["mean_return"] for r in rows]


def _step(rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray]:
    return rng.integers(0, 3, (n, 7, 7, 3), dtype=np.uint8), rng.integers(0, 4, n)


def test_frame_stack_is_cleared_where_an_episode_ends_and_matches_select_action():
    torch.manual_seed(0)
    actor = fresh_actor(dict(TINY), seed=0).eval()
    agent = ActorCritic(actor)
    rng = np.random.default_rng(0)
    k, n = actor.config.n_obs_steps, 2
    stack = FrameStack(n, k)
    steps = [_step(rng, n) for _ in range(9)]
    done_at = 6  # env 0's episode ends here: steps[6] is its new episode's first view
    for t, (image, direction) in enumerate(steps):
        done = torch.tensor([float(t == done_at), 0.0]) if t else None
        obs = stack.push(image, direction, done)
    assert obs["valid"][0].tolist() == [False] * (k - 3) + [True] * 3
    assert obs["valid"][1].all()
    assert not obs["grid"][0, : k - 3].any() and not obs["direction"][0, : k - 3].any()
    assert torch.equal(obs["grid"][1, -1], torch.as_tensor(steps[-1][0][1]))

    # The policy's own select_action after reset() sees the same stacks, so it gives the same logits.
    with torch.no_grad():
        features = agent._encode(actor.encoder, obs)
        ppo_logits = actor.action_logits(features)
    actor.reset()
    for image, direction in steps[done_at:]:
        batch = {GRID: torch.as_tensor(image[:1]), DIRECTION: torch.as_tensor(direction[:1]).view(1, 1)}
        select_logits = actor.select_action_logits(batch)
    torch.testing.assert_close(ppo_logits[:1], select_logits, atol=1e-6, rtol=0)


def test_args_refuse_bad_values():
    with pytest.raises(BadInputError, match="critic"):
        Args(critic="twin")
    with pytest.raises(BadInputError, match="unknown env 'memory-s99'"):
        Args(env="memory-s99")
    with pytest.raises(BadInputError, match="num_minibatches"):
        Args(num_envs=3, num_steps=5, num_minibatches=4)


def test_cli_fine_tunes_a_saved_policy_over_two_seeds(tmp_path, capsys):
    init = tmp_path / "bc"
    fresh_actor(dict(TINY), seed=0).save_pretrained(init)
    out = tmp_path / "ppo"
    argv = ["ppo", "--init", str(init), "--env", "memory-s7", "--steps", "256", "--seeds", "2"]
    argv += ["--num-envs", "2", "--eval-episodes", "2", "--out", str(out), "--quiet"]
    assert pomdp_cli.main(argv) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["seeds"] == ["seed0", "seed1"]
    assert summary["aggregate"]["eval_success"]["n"] == 2
    assert json.loads((out / "seed1" / "args.json").read_text())["init"] == str(init)
    assert pomdp_cli.main(["ppo", "--init", str(tmp_path / "missing")]) == 2
    assert "not a folder" in capsys.readouterr().err
