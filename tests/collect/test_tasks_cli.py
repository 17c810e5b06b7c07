"""``pomdp tasks``: the task table, generated from the env registry, as text and as JSON."""

import json

import pytest

from collect.envs import REFUSED, TASKS, get_task, make_env, task_names
from pomdp_cli import main as pomdp_main


def test_json_lists_every_registered_task_with_its_env_id_starts_and_step_limit(capsys):
    assert pomdp_main(["tasks", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert [row["task"] for row in rows] == list(TASKS)
    for row in rows:
        spec = TASKS[row["task"]]
        assert row["env_id"] == spec.env_id and row["starts"] == list(spec.starts)
        assert row["family"] == spec.family and row["suite"] == spec.suite
        assert row["per_mission"] == (spec.suite == "babyai")
        if spec.suite == "minigrid":
            env = make_env(row["task"])
            assert row["max_steps"] == env.unwrapped.max_steps > 0  # what truncates an episode
            env.close()
    memory = next(row for row in rows if row["task"] == "memory-s11")
    assert memory["max_steps"] == 5 * 11**2 and "left_room" in memory["starts"]


@pytest.mark.parametrize("level", ["babyai-bosslevel", "babyai-gotoseq-s5-r2", "babyai-gotolocal"])
def test_a_babyai_levels_bound_holds_every_episodes_own_limit(capsys, level):
    assert pomdp_main(["tasks", "--json", "--suite", "babyai"]) == 0
    rows = {row["task"]: row for row in json.loads(capsys.readouterr().out)}
    assert list(rows) == task_names("babyai")
    env = make_env(level)
    limits = set()
    for seed in range(40):  # the limit is set at reset from the mission: it varies with the seed
        env.reset(seed=seed)
        limits.add(env.unwrapped.max_steps)
    assert 0 < max(limits) <= rows[level]["max_steps"]
    if level != "babyai-gotolocal":
        assert len(limits) > 1


def test_text_table_has_one_row_per_task(capsys):
    assert pomdp_main(["tasks"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert lines[0].split() == ["TASK", "SUITE", "ENV", "ID", "FAMILY", "STARTS", "MAX", "STEPS"]
    assert lines[-1].startswith("(<=N: a BabyAI level sets its limit")
    lines = lines[:-1]
    assert [line.split()[0] for line in lines[1:]] == list(TASKS)
    assert all(TASKS[line.split()[0]].env_id in line for line in lines[1:])


def test_refused_lists_each_unserved_minigrid_id_with_the_reason_naming_it_gives(capsys):
    assert pomdp_main(["tasks", "--refused", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert [row["env_id"] for row in rows] == list(REFUSED) and rows
    for row in rows:
        try:
            get_task(row["env_id"])
        except Exception as err:  # noqa: BLE001  (the error's text is what is checked)
            assert row["reason"] in str(err)
        else:
            raise AssertionError(f"{row['env_id']} is refused but get_task serves it")
    assert pomdp_main(["tasks", "--refused"]) == 0
    assert "Dynamic-Obstacles" in capsys.readouterr().out
