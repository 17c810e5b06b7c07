"""A2D: the learned reward's update rule, the learnable env, the a2d expert, one round with lineage."""

import dataclasses
import json

import numpy as np
import pytest

from collect.cli import main as collect_main
from collect.collector import episode_seeds
from collect.envs import make_env
from collect.experts import make_expert
from collect.experts.gridbfs import FORWARD
from collect.experts.learnable_env import (
    CueTracker,
    LearnableMemoryEnv,
    LearnedReward,
    Trajectory,
    decode_state,
    memory_layout,
)
from methods.a2d.config import A2DConfig
from methods.a2d.loop import choose_seeds, run_a2d
from pomdp_datasets.errors import BadInputError
from pomdp_datasets.seeds import (
    EVAL_RESERVED,
    a2d_eval_seeds,
    a2d_update_seeds,
    eval_seeds,
    reserved_eval_seeds,
)
from pomdp_datasets.store import LocalStore

TASK = "memory-s11"
WIDTH = 11


def run(env, expert, seed: int) -> tuple[list[int], float, bool, bool]:
    """One expert episode: its actions, MiniGrid's last reward, success, and whether the cue was seen."""
    env.reset(seed=seed)
    expert.reset(env)
    actions, done, reward = [], False, 0.0
    while not done:
        actions.append(expert.act(env))
        _, reward, terminated, truncated, _ = env.step(actions[-1])
        done = terminated or truncated
    if not hasattr(expert, "observe"):
        return actions, reward, reward > 0, False
    expert.observe(env)
    return actions, reward, reward > 0, expert.seen()


# The update rule.


def test_credits_on_a_hand_worked_trajectory():
    # s0 -> s1 -> s2 -> s3 (terminal, reward 1), gamma 0.5: R_3 = 1, R_2 = 0 + 0.5 * 1, R_1 = 0.25,
    # R_0 = 0.125, i.e. R(s_t) = gamma * R(s_{t+1}) + r, the study's recursion read from the end.
    table = LearnedReward(WIDTH, memory_cap=2, gamma=0.5, alpha=0.5)
    a, b, c = table.state(1, 5, 0, 1), table.state(2, 5, 0, 1), table.state(3, 5, 0, 2)
    trajectory = Trajectory((a, b, c, b), (0.0, 0.0, 1.0))
    assert table.credits(trajectory) == [0.125, 0.25, 0.5, 1.0]
    # b is visited twice (credits 0.25 and 1.0): new states take their mean credit; c had 1.0 and
    # alpha = 0.5 moves it half way to its credit 0.5.
    table.values[c] = 1.0
    assert table.update([trajectory]) == 3
    assert table.values == {a: 0.125, b: 0.625, c: 0.75}
    assert table.visits == {a: 1, b: 2, c: 1}
    # Now a is known: a second update with a credit of 0.25 instead moves it half way too.
    table.update([Trajectory((a, b), (0.25,))])
    assert table.values[a] == pytest.approx(0.5 * 0.125 + 0.5 * 0.5 * 0.25)
    assert table.values[b] == pytest.approx(0.5 * 0.625 + 0.5 * 0.25)
    assert LearnedReward.from_dict(json.loads(table.to_json())).values == pytest.approx(table.values)


def test_wrong_terminal_credits_the_negative_reward_backward():
    table = LearnedReward(WIDTH, gamma=0.9, wrong_reward=-1.0)
    states = [table.state(x, 5, 0, 0) for x in (7, 8, 9)]
    wrong = Trajectory.from_outcome(states, success_reward=0.9, success=False, wrong=True, wrong_reward=-1.0)
    assert wrong.rewards == (0.0, -1.0)
    assert table.credits(wrong) == pytest.approx([-0.81, -0.9, -1.0])
    timeout = Trajectory.from_outcome(states, 0.9, success=False, wrong=False, wrong_reward=-1.0)
    assert table.credits(timeout) == [0.0, 0.0, 0.0]
    with pytest.raises(BadInputError, match="wrong_reward"):
        LearnedReward(WIDTH, wrong_reward=0.0)


# The learnable env.


def _face_cell(env, cell: tuple[int, int]) -> None:
    """Put the agent at the split (hallway_end + 1, h // 2), facing ``cell`` above or below it."""
    u = env.unwrapped
    u.agent_pos = np.array((cell[0], u.height // 2))
    u.agent_dir = 3 if cell[1] < u.height // 2 else 1


def test_learnable_env_pays_the_negative_reward_on_the_wrong_terminal():
    table = LearnedReward(WIDTH, wrong_reward=-1.0)
    env = LearnableMemoryEnv(make_env(TASK, "aisle"), table)
    env.reset(seed=3)
    _face_cell(env, env.unwrapped.failure_pos)
    _, reward, terminated, _, info = env.step(FORWARD)
    assert terminated and reward == -1.0
    x, y, _, _ = decode_state(WIDTH, info["info_state"], table.memory_cap)
    assert (x, y) == tuple(env.unwrapped.failure_pos)


def test_learnable_env_pays_the_learned_reward_elsewhere():
    table = LearnedReward(WIDTH)
    env = LearnableMemoryEnv(make_env(TASK, "aisle"), table, horizon=2)
    env.reset(seed=3)
    _face_cell(env, env.unwrapped.success_pos)
    success = table.state(*env.unwrapped.success_pos, 3 if env.unwrapped.success_pos[1] < 5 else 1, 0)
    table.values[success] = 0.25  # not MiniGrid's ~0.99: the learner's own return there
    _, reward, terminated, _, info = env.step(FORWARD)
    assert terminated and info["info_state"] == success and reward == 0.25
    # The horizon hands the look episode over and pays R of where it ends.
    _, info = env.reset(seed=3)
    table.values[info["info_state"] ^ 0] = 0.0
    _, r1, _, cut1, _ = env.step(0)
    _, r2, _, cut2, info = env.step(0)
    assert (r1, cut1, cut2) == (0.0, False, True) and r2 == table(info["info_state"])


def test_cue_age_follows_visibility():
    env = make_env(TASK, "aisle")
    env.reset(seed=0)
    u = env.unwrapped
    u.agent_pos, u.agent_dir = np.array((5, 5)), 0  # facing east: the cue is behind
    tracker = CueTracker(memory_cap=3)
    ages = [decode_state(WIDTH, tracker.reset(env), 3)[3]]
    for action in (0, 0, 0, 0, 0, 0):  # turn left: north, west (cue in view), south, east, north, west
        env.step(action)
        ages.append(decode_state(WIDTH, tracker.step(env), 3)[3])
    assert ages == [0, 0, 1, 2, 3, 3, 1]
    assert memory_layout(env).visible[(5 * WIDTH + 5) * 4 + 2]


# The a2d expert.


@pytest.mark.parametrize("unseen_handover", ["learned", "guess"])
def test_a2d_without_a_learned_reward_is_the_dp_expert(unseen_handover):
    env = make_env(TASK, "default")
    dp, a2d = make_expert("dp", TASK), make_expert("a2d", TASK, unseen_handover=unseen_handover)
    for seed in episode_seeds(0, 20):
        assert run(env, a2d, seed)[0] == run(env, dp, seed)[0]


def _learned_from_a_cue_reading_learner(start: str) -> LearnedReward:
    """The reward learned from a stand-in learner that picks right iff it has seen the cue (else it is
    wrong on odd seeds), on episodes of the exploring a2d expert (random look, then go)."""
    env = make_env(TASK, start)
    explorer = make_expert("a2d", TASK, temperature=1.0, memory_cap=4)
    table = LearnedReward(WIDTH, memory_cap=4)
    trajectories = []
    for seed in episode_seeds(1, 300):
        env.reset(seed=seed)
        explorer.reset(env)
        states, done = [explorer.tracker.state], False
        while not done:
            _, reward, terminated, truncated, _ = env.step(explorer.act(env))
            states.append(explorer.observe(env))
            done = terminated or truncated
        right = explorer.seen() or seed % 2 == 0
        trajectories.append(Trajectory.from_outcome(states, float(reward), right, not right, -1.0))
    table.update(trajectories)
    return table


@pytest.mark.parametrize("start", ["aisle", "default"])
def test_a2d_expert_on_a_learned_reward_sees_the_cue_and_succeeds(start, tmp_path):
    path = tmp_path / "reward.json"
    path.write_text(_learned_from_a_cue_reading_learner(start).to_json())
    expert = make_expert("a2d", TASK, reward=str(path))
    env = make_env(TASK, start)
    outcomes = [run(env, expert, seed)[2:] for seed in episode_seeds(2, 40)]
    assert all(success and seen for success, seen in outcomes)
    params = expert.params()
    assert params["reward_states"] == len(params["reward"]["values"]) > 0
    assert params["reward_sha256"].startswith("sha256:")


def test_a_guess_expert_never_hands_over_before_the_cue_is_seen(tmp_path):
    """A learner that looks by itself earns a high return even where the cue is still unseen; a
    ``learned`` expert then hands over at once, and go takes the correct turn without the cue ever in
    view. With ``guess`` the same table makes the expert show the cue first."""
    table = LearnedReward(WIDTH, memory_cap=2)
    for x in range(WIDTH):
        for y in range(WIDTH):
            for direction in range(4):
                for m in range(3):
                    table.values[table.state(x, y, direction, m)] = 0.9 if m == 0 else 0.5
    path = tmp_path / "reward.json"
    path.write_text(table.to_json())
    env = make_env(TASK, "default")
    outcomes = {}
    for mode in ("learned", "guess"):
        expert = make_expert("a2d", TASK, reward=str(path), unseen_handover=mode)
        outcomes[mode] = [run(env, expert, seed)[2:] for seed in episode_seeds(3, 20)]
        assert expert.params()["unseen_handover"] == mode
    assert all(success and not seen for success, seen in outcomes["learned"])
    assert all(success and seen for success, seen in outcomes["guess"])
    with pytest.raises(BadInputError, match="unseen_handover.*learned.*guess"):
        make_expert("a2d", TASK, unseen_handover="never")


def test_collect_cli_runs_the_a2d_expert_with_defaults_and_json_params(tmp_path, capsys):
    store = tmp_path / "store"

    def collect_a2d(*extra: str) -> int:
        return collect_main(
            ["--env", TASK, "--expert", "a2d", "--episodes", "3", "--store", str(store), *extra]
        )

    assert collect_a2d("--start", "aisle", "--quiet") == 0
    assert capsys.readouterr().out.strip().endswith("memory-s11-a2d-aisle@r1")
    params = '{"look_steps": 4, "chooser": "fixed", "temperature": 0.5, "seed": 2}'
    assert collect_a2d("--start", "aisle", "--quiet", "--expert-params", params) == 0
    manifest = LocalStore(store).manifest("memory-s11-a2d-aisle@r2")
    assert manifest.expert_params["look_steps"] == 4 and manifest.expert_params["chooser"] == "fixed"
    assert collect_a2d("--expert-params", '{"look_stepz": 4}') == 2


# Rounds.


def test_choose_seeds_skews_the_order_of_the_choice_objects():
    seeds = choose_seeds(TASK, "default", 0, 40, 0.75)
    env = make_env(TASK, "default")
    tops = []
    for seed in seeds:
        env.reset(seed=seed)
        u = env.unwrapped
        tops.append(type(u.grid.get(u.success_pos[0], u.height // 2 - 2)).__name__)
    assert len(set(seeds)) == 40 and tops.count("Key") == 30
    assert choose_seeds(TASK, "default", 0, 40, None) == episode_seeds(0, 40)


@pytest.fixture
def loop_seeds(monkeypatch) -> list[int]:
    """The reset seeds of every episode the A2D loop runs itself (evaluations, reward updates), in order."""
    from methods.a2d import learner_rollouts

    used: list[int] = []
    real = learner_rollouts._rollouts

    def recording(agent, config, start, seeds, *engine):
        used.extend(seeds)
        return real(agent, config, start, seeds, *engine)

    monkeypatch.setattr(learner_rollouts, "_rollouts", recording)
    return used


def test_the_loops_seeds_are_never_pomdp_evals(tmp_path, loop_seeds):
    """Every episode the loop runs itself (evaluations, reward updates, the final policy's evaluation) is
    on a seed that ``pomdp eval`` does not use, with the run's own root seed or its default, 0."""
    used = loop_seeds
    run_a2d(tiny_a2d(tmp_path, seed=3, rounds=2, final_pass=True), LocalStore(tmp_path / "store"))
    # Two rounds of 2 evaluation and 2 update episodes, then the final policy on the last round's 2.
    assert len(used) == 2 * (2 + 2) + 2
    assert used[-2:] == a2d_eval_seeds(3, 1, 2) and set(used[-2:]) < set(used[4:8])
    for root in (3, 0):
        assert not set(used) & set(eval_seeds(root, EVAL_RESERVED))
    # By construction, not by luck: the streams skip the reserved seeds at every size.
    reserved = set(eval_seeds(0, 50)) | {a2d_update_seeds(0, 0, 1, reserved=set())[0]}
    assert a2d_update_seeds(0, 0, 5, reserved=reserved)[0] not in reserved
    assert len(a2d_eval_seeds(0, 1, 300)) == 300 and not set(a2d_eval_seeds(0, 1, 300)) & reserved_eval_seeds(
        0
    )


def tiny_a2d(tmp_path, **changes) -> A2DConfig:
    settings = dict(
        env=TASK,
        start="aisle",
        out=str(tmp_path / "out"),
        rounds=2,
        episodes=6,
        epochs=1,
        policy="lstm",
        policy_overrides={"lstm_hidden_dim": 16, "feature_dim": 16, "head_hidden_dim": 16},
        eval_starts=("aisle",),
        eval_episodes=2,
        update_episodes=2,
        target=1.1,
        final_pass=False,  # the tests of the final pass ask for it
    )
    return A2DConfig(**{**settings, **changes})


def test_a2d_rounds_publish_versions_with_lineage(tmp_path):
    store = LocalStore(tmp_path / "store")
    config = tiny_a2d(tmp_path, belief_weight=2.0)
    records = run_a2d(config, store)
    assert [r["dataset"] for r in records] == ["memory-s11-a2d-aisle@r1", "memory-s11-a2d-aisle@r2"]
    first, second = (store.manifest(r["dataset"]) for r in records)
    assert first.parent is None and first.extra["a2d"]["adapted_to"] is None
    assert second.parent == "memory-s11-a2d-aisle@r1"
    adapted = second.extra["a2d"]["adapted_to"]
    assert (
        adapted["trained_on"] == "memory-s11-a2d-aisle@r1" and adapted["content_hash"] == first.content_hash
    )
    policy_config = json.loads(
        (tmp_path / "out" / "round-0" / "policy" / "final" / "config.json").read_text()
    )
    belief = policy_config["belief"]
    assert belief["weight"] == 2.0 and belief["targets"] and belief["objects"] == "relations"
    assert adapted["policy"] == records[0]["policy"]
    assert (
        second.expert == "a2d"
        and second.expert_params["reward_sha256"] == second.extra["a2d"]["reward_sha256"]
    )
    assert records[1]["env_steps"]["total_so_far"] > records[0]["env_steps"]["total_so_far"]
    with pytest.raises(BadInputError, match="already holds an a2d run"):
        run_a2d(config, store)


def test_a_train_layouts_run_never_meets_a_test_layout(tmp_path, loop_seeds):
    """Collections, evaluations and reward updates of ``--layouts train`` start only from train layouts."""
    from collect.envs.layouts import reset_layouts
    from pomdp_datasets.layouts import layout_split, version_layouts

    used = loop_seeds
    store = LocalStore(tmp_path / "store")
    config = tiny_a2d(
        tmp_path,
        env="memory-s13-random",
        start="default",
        eval_starts=("default",),
    )
    records = run_a2d(dataclasses.replace(config, layouts="train", episodes=20), store)
    loop_layouts = reset_layouts("memory-s13-random", "default", used)
    assert len(used) == 2 * (2 + 2) and {layout_split(layout) for layout in loop_layouts} == {"train"}
    for record in records:
        manifest = store.manifest(record["dataset"])
        assert {layout_split(layout) for layout in version_layouts(store.path(manifest.ref))} == {"train"}
        assert manifest.extra["layout_split"]["split"] == "train"
        assert manifest.extra["layout_split"]["skipped_seeds"] > 0
        assert manifest.expert_params["unseen_handover"] == "guess"
    # The held-out study's learner, by default: the turn as a target, an action head reading the belief.
    learner = json.loads((tmp_path / "out" / "round-0" / "policy" / "final" / "config.json").read_text())
    belief = learner["belief"]
    assert belief["objects"] == "relations" and belief["head_reads_belief"] and belief["seen_only"]
    assert "same_type[0,1]" in {t["name"] for t in belief["targets"]}
    # Without a split the same loop meets test layouts too: the filter is what keeps them out.
    every = reset_layouts("memory-s13-random", "default", a2d_eval_seeds(0, 0, 200))
    assert "test" in {layout_split(layout) for layout in every}


def test_an_action_head_reading_the_belief_without_the_belief_loss_is_refused_when_built(tmp_path):
    message = "belief.weight=0 is plain behaviour cloning, .* so belief.head_reads_belief would do nothing"
    with pytest.raises(BadInputError, match=message):
        tiny_a2d(tmp_path, belief_weight=0.0, policy_overrides={"belief.head_reads_belief": True})
    with pytest.raises(BadInputError, match="belief.objects must be one of types, relations, got 'cells'"):
        tiny_a2d(tmp_path, round_objects="cells")
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize(
    ("changes", "learner_objects", "final_objects"),
    [
        ({}, "relations", None),
        ({"round_objects": "types"}, "types", None),
        ({"policy_overrides": {"belief.objects": "types"}}, "types", "types"),
        ({"policy_overrides": {"belief": {"objects": "relations"}}}, "relations", "relations"),
        ({"belief_weight": 0.0}, None, None),
        ({"policy_overrides": {"belief.weight": 0}}, None, None),
    ],
    ids=["default", "round-types", "overrides-dotted", "overrides-whole", "plain", "plain-override"],
)
def test_the_rounds_learners_ask_for_round_objects_unless_told_otherwise(
    tmp_path, changes, learner_objects, final_objects
):
    """The rounds' learners get ``belief.objects=round_objects`` unless the policy overrides set it or the
    belief loss is off; the final learner keeps the policy's own settings (None: its default, types)."""
    config = tiny_a2d(tmp_path, **changes)
    learner, final = config.learner_config("d@r1", "a"), config.final_config("d@r1", "b")
    learned, deployed = learner.policy_fields(), final.policy_fields()
    assert learned.get("belief", {}).get("objects") == learner_objects
    assert deployed.get("belief", {}).get("objects") == final_objects
    # Everything else is the same run: the other policy fields, the belief weight, the epochs, the batch.
    assert {k: v for k, v in learned.get("belief", {}).items() if k != "objects"} == {
        k: v for k, v in deployed.get("belief", {}).items() if k != "objects"
    }
    assert {k: v for k, v in learned.items() if k != "belief"} == {
        k: v for k, v in deployed.items() if k != "belief"
    }
    assert (learner.epochs, learner.batch_size, learner.dataset) == (final.epochs, final.batch_size, "d@r1")
    assert (learner.out, final.out) == ("a", "b")


def test_the_run_defaults_are_the_held_out_recipe(tmp_path):
    config = A2DConfig(env=TASK, out=str(tmp_path / "out"))
    assert (config.epochs, config.batch_size, config.unseen_handover) == (40, 32, "guess")
    assert config.round_objects == "relations" and config.final_pass is True


def test_a_split_with_no_layout_for_a_start_is_refused_when_the_run_is_built(tmp_path):
    with pytest.raises(BadInputError, match="memory-s11 from midpoint has 4 layouts"):
        tiny_a2d(tmp_path, eval_starts=("aisle", "midpoint"), layouts="test")
