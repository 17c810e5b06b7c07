"""The recorder stores exactly what the env showed and did, step by step, whatever the episode length."""

import numpy as np
import pytest

from collect.envs import make_env
from collect.recorder import EpisodeRecorder, encode_grid

ACTIONS = (2, 3, 5, 1, 2, 2, 3, 5, 0, 2, 2, 1)  # forward, pickup, toggle, turns: DoorKey's grid changes


def plain_recording(task: str, seed: int, actions) -> dict[str, list]:
    """The same steps recorded by hand from a bare env."""
    env = make_env(task)
    obs, _ = env.reset(seed=seed)
    base = env.unwrapped
    out: dict[str, list] = {k: [] for k in ("grid", "direction", "env_state", "action", "reward", "done")}
    for action in actions:
        carried = base.carrying.encode() if base.carrying is not None else (0, 0, 0)
        state = np.concatenate(
            [encode_grid(base.grid).reshape(-1), [*base.agent_pos, base.agent_dir, *carried]]
        )
        out["grid"].append(obs["image"].copy())
        out["direction"].append(obs["direction"])
        out["env_state"].append(state.astype(np.uint8))
        obs, reward, terminated, truncated, _ = env.step(action)
        out["action"].append(action)
        out["reward"].append(reward)
        out["done"].append(terminated or truncated)
        if terminated or truncated:
            break
    return out


@pytest.mark.parametrize("task", ["doorkey-8x8", "memory-s11"], ids=str)
def test_recording_equals_a_plain_loop(task):
    recorder = EpisodeRecorder(make_env(task))
    for seed in range(5):
        recorder.reset(seed=seed)
        expected = plain_recording(task, seed, ACTIONS)
        for action in ACTIONS[: len(expected["action"])]:
            recorder.step(action)
        episode = recorder.pop_episode()
        assert episode.seed == seed and len(episode) == len(expected["action"])
        for name, values in expected.items():
            np.testing.assert_array_equal(getattr(episode, name), np.array(values), err_msg=name)


def test_a_batch_holds_each_episode_as_recorded_alone():
    task = "doorkey-8x8"  # pickups and toggles: the grid part of the state changes within episodes
    alone = EpisodeRecorder(make_env(task))
    together = EpisodeRecorder(make_env(task))
    expected = []
    for seed in range(4):
        for recorder in (alone, together):
            recorder.reset(seed=seed)
            for action in ACTIONS[: 5 + seed]:
                recorder.step(action)
        expected.append(alone.pop_episode())
    together.reset(seed=99)  # reset again before any step: that episode is not kept
    batch = together.pop_batch()
    assert list(batch.seeds) == [0, 1, 2, 3] and list(batch.lengths) == [5, 6, 7, 8]
    for got, want in zip(batch.episodes(), expected, strict=True):
        for name in ("grid", "direction", "env_state", "action", "reward", "done", "success"):
            np.testing.assert_array_equal(getattr(got, name), getattr(want, name), err_msg=name)


def test_a_long_episode_keeps_every_step():
    env = make_env("memory-s11", max_steps=100)
    recorder = EpisodeRecorder(env)
    recorder.reset(seed=0)
    for _ in range(20):
        recorder.step(0)  # turning left never ends the episode
    episode = recorder.pop_episode()
    assert len(episode) == 20
    np.testing.assert_array_equal(episode.direction, (episode.direction[0] - np.arange(20)) % 4)
    np.testing.assert_array_equal(episode.env_state[:, -4], episode.direction)


def test_pop_needs_steps_and_ends_the_episode():
    recorder = EpisodeRecorder(make_env("memory-s11"))
    recorder.reset(seed=0)
    with pytest.raises(RuntimeError, match="no recorded steps"):
        recorder.pop_batch()
    recorder.reset(seed=0)
    recorder.step(2)
    recorder.pop_batch()
    with pytest.raises(RuntimeError, match="reset"):
        recorder.step(2)


def test_popped_episodes_do_not_share_memory():
    recorder = EpisodeRecorder(make_env("memory-s11"))
    recorder.reset(seed=0)
    recorder.step(2)
    first = recorder.pop_episode()
    kept = first.grid.copy()
    recorder.reset(seed=1)
    recorder.step(1)
    recorder.pop_episode()
    np.testing.assert_array_equal(first.grid, kept)


def test_a_label_is_recorded_in_place_of_the_action_taken_and_a_cut_ends_the_episode():
    recorder = EpisodeRecorder(make_env("doorkey-8x8"))
    recorder.reset(seed=4)
    with pytest.raises(RuntimeError, match="recorded step"):
        recorder.cut()
    taken, labels = ACTIONS[:6], [2, 2, 1, 0, 3, 5]
    for action, label in zip(taken, labels, strict=True):
        recorder.step(action, label=label)
    recorder.cut()
    with pytest.raises(RuntimeError, match="reset"):
        recorder.step(2)
    episode = recorder.pop_episode()
    expected = plain_recording("doorkey-8x8", 4, taken)  # the views follow the actions taken
    assert np.array_equal(episode.grid, np.stack(expected["grid"]))
    assert np.array_equal(episode.env_state, np.stack(expected["env_state"]))
    assert episode.action.tolist() == labels
    assert episode.done.tolist() == [False] * 5 + [True] and not episode.success.any()
