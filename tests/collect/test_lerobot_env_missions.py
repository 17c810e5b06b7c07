"""``lerobot-eval``'s loop hands our env's mission (``task_description``) to a mission-reading policy as
``task``, through its processors, on every step."""

import torch
from lerobot.configs.policies import PreTrainedConfig
from lerobot.envs.factory import make_env as lerobot_make_env
from lerobot.envs.factory import make_env_pre_post_processors
from lerobot.policies.factory import get_policy_class, make_policy, make_pre_post_processors
from lerobot.scripts.lerobot_eval import eval_policy

from collect.envs import make_env
from collect.lerobot_env import ENV_TYPE, LeRobotMiniGridEnv, PomdpMiniGridEnv
from policies.common.configuration_mission import build_vocabulary
from tests.fixtures.policies import task_features, tiny_config

TASK, START, EPISODES, STEPS = "memory-s7", "default", 2, 4


def test_task_description_is_the_current_mission():
    env = LeRobotMiniGridEnv(TASK, START)
    env.reset(seed=5)
    assert env.task_description == make_env(TASK, START).reset(seed=5)[0]["mission"]


def test_lerobot_eval_gives_a_mission_policy_its_task(tmp_path):
    mission = make_env(TASK, START).reset(seed=0)[0]["mission"]
    config = tiny_config("pomdp_lstm", task_features(7), mission={"vocabulary": build_vocabulary([mission])})
    torch.manual_seed(0)
    get_policy_class("pomdp_lstm")(config).save_pretrained(tmp_path)
    for processor in make_pre_post_processors(config, dataset_stats=None):
        processor.save_pretrained(tmp_path)
    env_config = PomdpMiniGridEnv(task=TASK, start=START, render_mode=None, episode_length=STEPS)
    policy_config = PreTrainedConfig.from_pretrained(tmp_path)
    policy_config.pretrained_path = tmp_path
    policy = make_policy(policy_config, env_cfg=env_config)
    assert policy.mission_encoder is not None
    tasks, select_action = [], policy.select_action

    def spy(batch, **kwargs):
        tasks.append(list(batch["task"]))
        return select_action(batch, **kwargs)

    policy.select_action = spy
    preprocessor, postprocessor = make_pre_post_processors(policy_config, pretrained_path=str(tmp_path))
    env_preprocessor, env_postprocessor = make_env_pre_post_processors(env_config, policy_config)
    vec = lerobot_make_env(env_config, n_envs=2)[ENV_TYPE][0]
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
    missions = [make_env(TASK, START).reset(seed=1000 + i)[0]["mission"] for i in range(EPISODES)]
    assert tasks == [missions] * STEPS
    assert [e["seed"] for e in info["per_episode"]] == [1000, 1001]
