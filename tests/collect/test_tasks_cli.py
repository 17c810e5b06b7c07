"""``pomdp tasks``: the task table, generated from the env registry, as text and as JSON."""

import json

from collect.envs import REFUSED, TASKS, get_task, make_env
from pomdp_cli import main as pomdp_main


def test_json_lists_every_registered_task_with_its_env_id_starts_and_step_limit(capsys):
    assert pomdp_main(["tasks", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert [row["task"] for row in rows] == list(TASKS)
    for row in rows:
        spec = TASKS[row["task"]]
        assert row["env_id"] == spec.env_id and row["starts"] == list(spec.starts)
        assert row["family"] == spec.family
        env = make_env(row["task"])
        assert row["max_steps"] == env.unwrapped.max_steps > 0  # what truncates an episode
        env.close()
    memory = next(row for row in rows if row["task"] == "memory-s11")
    assert memory["max_steps"] == 5 * 11**2 and "left_room" in memory["starts"]


def test_text_table_has_one_row_per_task(capsys):
    assert pomdp_main(["tasks"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert lines[0].split() == ["TASK", "ENV", "ID", "FAMILY", "STARTS", "MAX", "STEPS"]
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
