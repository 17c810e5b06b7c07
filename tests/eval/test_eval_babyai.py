"""Evaluating on BabyAI levels: each episode's own step limit (set at reset from its mission) is the
reward's denominator, the bot and dp run as agents, and a bot on a MiniGrid task is refused."""

import pytest

from collect.envs import make_env, step_limit
from eval.agents import make_agent
from eval.metrics import study_reward
from eval.rollout import evaluate
from pomdp_datasets.errors import BadInputError

LEVEL = "babyai-gotoseq-s5-r2"  # its limit is 100 per navigation: 1 to 4 navigations by mission


def test_each_episodes_reward_uses_its_own_step_limit_and_the_result_the_bound():
    result = evaluate(make_agent("bot"), LEVEL, episodes=12, seed=3)
    env = make_env(LEVEL)
    for record in result.records:
        env.reset(seed=record.seed)
        assert record.max_steps == env.unwrapped.max_steps
        assert record.reward == study_reward(record.length, record.max_steps, record.success)
    assert len({r.max_steps for r in result.records}) > 1
    assert result.max_steps == step_limit(LEVEL) >= max(r.max_steps for r in result.records)
    assert result.success_rate == 1.0


def test_dp_is_never_longer_than_the_bot_on_the_same_evaluation_seeds():
    bot = evaluate(make_agent("bot"), "babyai-keycorridor-s3-r1", episodes=8, seed=0)
    dp = evaluate(make_agent("dp"), "babyai-keycorridor-s3-r1", episodes=8, seed=0)
    assert [r.seed for r in bot.records] == [r.seed for r in dp.records]
    assert all(
        d.success and b.success and d.length <= b.length for d, b in zip(dp.records, bot.records, strict=True)
    )
    assert dp.mean_length < bot.mean_length  # the bot explores for the key the planner walks straight to


def test_the_bot_as_an_agent_on_a_minigrid_task_is_one_line():
    with pytest.raises(BadInputError, match="serves BabyAI levels only") as err:
        evaluate(make_agent("bot"), "doorkey-8x8", episodes=2)
    assert "\n" not in str(err.value)
