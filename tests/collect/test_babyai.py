"""BabyAI levels as tasks: the names, quiet resets, the bot and dp experts on the real levels, their
refusals, and collections of both stored, loaded and hashed like any other."""

import copy
import re

import gymnasium
import numpy as np
import pytest
from lerobot.datasets.lerobot_dataset import LeRobotDataset
from minigrid.envs.babyai.core.verifier import GoToInstr, OpenInstr, PickupInstr
from minigrid.utils.baby_ai_bot import BabyAIBot

from collect.cli import main as collect_main
from collect.envs import TASKS, get_task, make_env, task_names
from collect.envs.minigrid_ids import env_class, short_name
from collect.experts import make_expert
from collect.experts.bot import BOT_REFUSED
from collect.experts.dp import DP_REFUSED, DPExpert
from collect.experts.fullstate import FullStatePlanner
from collect.experts.fullstate.goals import UNREACHABLE
from collect.experts.fullstate.instructions import LEVELS, SEQUENCE_LEVELS
from pomdp_datasets.errors import BadInputError
from pomdp_datasets.seeds import collection_seeds
from pomdp_datasets.store import STAGING, LocalStore
from tests.collect.bfs_oracle import babyai_state_key, shortest_solution
from tests.collect.test_planner import replay

BABYAI_IDS = sorted(s for s in gymnasium.registry if s.startswith("BabyAI-"))
SERVED = {GoToInstr, PickupInstr, OpenInstr}
# One id per level class, for the checks that sample seeds of every class.
BY_CLASS = {env_class(gymnasium.registry[i]): i for i in reversed(BABYAI_IDS)}
# Small levels, every served instruction (strict ones too), locked doors and a key in a box.
SMALL = [
    "BabyAI-GoToRedBallNoDists-v0",
    "BabyAI-GoToLocalS5N2-v0",
    "BabyAI-GoToDoor-v0",
    "BabyAI-PickupDistDebug-v0",
    "BabyAI-OpenDoorDebug-v0",
    "BabyAI-UnlockLocal-v0",
    "BabyAI-KeyInBox-v0",
]
# Put next and sequences (sequences.py): small levels of each class, strict clauses too.
SEQUENCES = [
    "BabyAI-PutNextS4N1-v0",
    "BabyAI-PutNextLocalS5N3-v0",
    "BabyAI-GoToSeqS5R2-v0",
    "BabyAI-OpenRedBlueDoorsDebug-v0",
    "BabyAI-OpenDoorsOrderN2-v0",
    "BabyAI-MoveTwoAcrossS5N2-v0",
]


def run_bot(env_id: str, seed: int) -> tuple[bool, int]:
    env = gymnasium.make(env_id)
    env.reset(seed=seed)
    bot = BabyAIBot(env)
    for steps in range(1, env.unwrapped.max_steps + 1):
        _, reward, terminated, truncated, _ = env.step(bot.replan())
        if terminated or truncated:
            return reward > 0, steps
    return False, env.unwrapped.max_steps


def test_every_babyai_id_is_a_task_named_by_the_rule():
    babyai = task_names("babyai")
    assert sorted(get_task(t).env_id for t in babyai) == BABYAI_IDS and len(BABYAI_IDS) == 96
    assert all(TASKS[t].suite == "babyai" and t == short_name(TASKS[t].env_id) for t in babyai)
    assert len(set(babyai)) == 96 and not set(babyai) & set(task_names("minigrid"))
    assert short_name("BabyAI-GoToLocalS8N7-v0") == "babyai-gotolocal-s8-n7"
    assert get_task("BabyAI-KeyCorridorS3R1-v0").name == "babyai-keycorridor-s3-r1"
    assert get_task("babyai-keycorridor-s3-r1").family == "babyai-keycorridor"
    assert get_task("keycorridor-s3-r1").env_id == "MiniGrid-KeyCorridorS3R1-v0"  # MiniGrid's own
    with pytest.raises(BadInputError, match="nearest valid: BabyAI-GoToLocal-v0"):
        get_task("BabyAI-GoToLocl-v0")
    with pytest.raises(BadInputError, match="'space'.*valid choices: minigrid, babyai"):
        task_names("space")


def test_a_level_resets_without_printing_its_rejected_layouts(capsys):
    raw, quiet = gymnasium.make("BabyAI-GoTo-v0"), make_env("babyai-goto")
    for seed in range(6):
        raw.reset(seed=seed)
    assert "Sampling rejected" in capsys.readouterr().out  # what the level prints by itself
    for seed in range(6):
        obs, _ = quiet.reset(seed=seed)
        assert obs["mission"] == raw.reset(seed=seed)[0]["mission"]
    capsys.readouterr()
    for seed in range(6):
        quiet.reset(seed=seed)
    assert capsys.readouterr().out == ""


@pytest.mark.parametrize("level", sorted(BY_CLASS), ids=sorted(BY_CLASS))
def test_the_planners_levels_make_only_instructions_it_serves(level):
    env = make_env(BY_CLASS[level])
    kinds = set()
    for seed in range(12):
        env.reset(seed=seed)
        kinds.add(type(env.unwrapped.instrs))
    assert (level in LEVELS) == (kinds <= SERVED), kinds
    assert (level in LEVELS) != (level in SEQUENCE_LEVELS)  # every class has a rule, one only


@pytest.mark.parametrize("env_id", SMALL)
def test_dp_plans_succeed_in_the_real_level_and_are_shortest(env_id):
    env, planner = make_env(env_id), FullStatePlanner()
    oracle_checked = 0
    for seed in range(12):
        env.reset(seed=seed)
        planner.reset(env)
        plan = planner.plan
        assert planner.value(env) == len(plan) > 0 and replay(env_id, seed, plan), f"seed {seed}"
        if len(plan) <= 8 and oracle_checked < 3:  # the deep-copying oracle is slow beyond that
            assert shortest_solution(env, max_depth=len(plan), clone=copy.deepcopy) == len(plan), seed
            oracle_checked += 1
    assert oracle_checked >= 1


@pytest.mark.parametrize("env_id", SEQUENCES)
def test_dp_plans_put_next_and_sequences_that_win_and_are_shortest_from_a_detour(env_id):
    """A detour near the end makes the planner read the verifier's progress mid-episode; from there the
    deep-copying oracle, which tells states apart by the verifier's own state too, agrees on the length."""
    env, planner = make_env(env_id), FullStatePlanner()
    rng = np.random.default_rng(0)
    checked = 0
    for seed in range(10):
        env.reset(seed=seed)
        planner.reset(env)
        plan = planner.plan
        assert planner.value(env) == len(plan) > 0 and replay(env_id, seed, plan), f"seed {seed}"
        for _ in range(max(0, len(plan) - 4)):
            env.step(planner.act(env))
        _, _, terminated, truncated, _ = env.step(int(rng.integers(0, 6)))  # any action but done
        if terminated or truncated:
            continue
        togo = planner.value(env)
        if togo <= 6 and checked < 4:
            found = shortest_solution(env, tuple(range(6)), togo, copy.deepcopy, babyai_state_key)
            assert found == togo, f"seed {seed}"
            checked += 1
        for _ in range(togo):
            _, reward, terminated, truncated, _ = env.step(planner.act(env))
        assert terminated and reward > 0, f"seed {seed}"
    assert checked >= 2


def test_a_strict_debug_sequence_cannot_be_won_and_dp_says_so():
    """OpenDoorsOrderN2Debug asks "open A, then open B" with strict clauses: at the toggle that opens A the
    verifier asks B too, facing A, and B's strict clause fails. The planner finds no plan, and the oracle
    exhausts every state the level can reach (the verifier's included) without a success."""
    env, planner = make_env("BabyAI-OpenDoorsOrderN2Debug-v0"), FullStatePlanner()
    seeds = []
    for seed in range(30):
        env.reset(seed=seed)
        if ", then " in env.unwrapped.mission or " after you " in env.unwrapped.mission:
            planner.reset(env)
            assert planner.value(env) == UNREACHABLE, seed
            seeds.append(seed)
    assert len(seeds) >= 3
    env.reset(seed=seeds[0])
    limit = env.unwrapped.max_steps
    assert shortest_solution(env, tuple(range(6)), limit, copy.deepcopy, babyai_state_key) is None


@pytest.mark.parametrize(
    "env_id",
    [
        "BabyAI-GoToLocal-v0",
        "BabyAI-GoToObjMazeS4-v0",
        "BabyAI-PickupLoc-v0",
        "BabyAI-OpenDoor-v0",
        "BabyAI-UnlockLocalDist-v0",
        "BabyAI-KeyCorridorS3R1-v0",
        "BabyAI-BlockedUnlockPickup-v0",
        "BabyAI-ActionObjDoor-v0",
        "BabyAI-PutNextLocal-v0",
        "BabyAI-GoToSeqS5R2-v0",
        "BabyAI-OpenTwoDoors-v0",
        "BabyAI-MoveTwoAcrossS5N2-v0",
    ],
)
def test_dp_is_never_longer_than_the_bot_on_the_same_seed(env_id):
    env, planner = make_env(env_id), FullStatePlanner()
    for seed in range(10):
        env.reset(seed=seed)
        planner.reset(env)
        solved, bot_steps = run_bot(env_id, seed)
        assert solved and len(planner.plan) <= bot_steps, f"seed {seed}"


def _collect(capsys, store, *argv) -> tuple[int, str, str]:
    code = collect_main([*argv, "--store", str(store), "--quiet"])
    out, err = capsys.readouterr()
    return code, out.strip(), err


@pytest.mark.parametrize("expert", ["bot", "dp"])
def test_both_experts_collect_a_level_that_lerobot_loads_with_its_missions(capsys, tmp_path, expert):
    argv = ["--env", "BabyAI-GoToLocalS6N3-v0", "--expert", expert, "--episodes", "6", "--seed", "3"]
    hashes = []
    for label, extra in (("a", []), ("b", ["--workers", "2"])):
        code, out, err = _collect(capsys, tmp_path / label, *argv, *extra)
        assert code == 0, err
        manifest = LocalStore(tmp_path / label).manifest(out.splitlines()[-1])
        hashes.append(manifest.content_hash)
    assert out.splitlines()[-1] == f"babyai-gotolocal-s6-n3-{expert}-default@r1"
    assert manifest.success_rate == 1.0 and manifest.expert == expert
    assert hashes[0] == hashes[1]  # same seed, same bytes, however many workers
    dataset = LeRobotDataset(manifest.name, root=LocalStore(tmp_path / "b").path(out.splitlines()[-1]))
    env = make_env("babyai-gotolocal-s6-n3")
    missions = [env.reset(seed=s)[0]["mission"] for s in collection_seeds(3, 6)]
    assert [dataset[i]["task"] for i in range(len(dataset)) if dataset[i]["frame_index"] == 0] == missions
    assert "observation.environment_state" in dataset[0]


def test_dp_takes_fewer_steps_than_the_bot_on_a_stored_level(capsys, tmp_path):
    frames = {}
    for expert in ("bot", "dp"):
        argv = ["--env", "babyai-keycorridor-s3-r1", "--expert", expert, "--episodes", "8", "--seed", "0"]
        code, out, err = _collect(capsys, tmp_path, *argv)
        assert code == 0, err
        frames[expert] = LocalStore(tmp_path).manifest(out.splitlines()[-1]).frames
    assert frames["dp"] < frames["bot"]


@pytest.mark.parametrize(
    ("argv", "words"),
    [
        (["--env", "doorkey-8x8", "--expert", "bot"], ["BabyAI levels only", "MiniGrid-DoorKey-8x8-v0"]),
        (["--env", "babyai-bosslevel", "--expert", "dp"], ["BabyAI-BossLevel-v0", "planned", "--expert bot"]),
        (["--env", "babyai-gotolocl", "--expert", "bot"], ["'babyai-gotolocl'", "babyai-gotolocal"]),
    ],
    ids=["bot-on-minigrid", "dp-on-a-level-too-large-to-search", "unknown-level"],
)
def test_an_expert_that_cannot_serve_a_level_is_one_line_exit_2_and_writes_nothing(
    capsys, tmp_path, argv, words
):
    code, _, err = _collect(capsys, tmp_path, *argv, "--episodes", "2")
    assert code == 2 and len(err.strip().splitlines()) == 1 and "Traceback" not in err, err
    assert all(w in err for w in words), err
    store = LocalStore(tmp_path)
    assert store.names() == []
    assert not (store.root / STAGING).exists() or list((store.root / STAGING).iterdir()) == []


def test_the_bot_refuses_the_levels_it_is_measured_to_fail():
    for env_id, reason in BOT_REFUSED.items():
        with pytest.raises(BadInputError, match=f"does not serve {env_id}"):
            make_expert("bot", env_id)
        assert re.search(r"solved \d+ of \d+ seeds", reason)
    assert make_expert("bot", "babyai-gotolocal").name == "bot"


def test_dp_refuses_the_levels_it_is_measured_to_fail_and_still_measures_them():
    assert "BabyAI-BossLevel-v0" in DP_REFUSED
    for env_id, reason in DP_REFUSED.items():
        with pytest.raises(BadInputError, match=f"does not serve {env_id}"):
            make_expert("dp", env_id)
        assert re.search(r"planned \d+ of \d+ seeds", reason)
        assert DPExpert.measuring(env_id).name == "dp"
    assert make_expert("dp", "babyai-putnext-s4-n1").name == "dp"
