"""The README's task tables (written by ``benchmarks/task_table.py``) list exactly the registry's tasks."""

import re
from pathlib import Path

from collect.envs import REFUSED, TASKS, task_names
from collect.experts.bot import BOT_REFUSED
from collect.experts.dp import DP_REFUSED, DPExpert
from pomdp_datasets.errors import BadInputError

README = Path(__file__).resolve().parents[1] / "README.md"


def _between(begin: str, end: str) -> str:
    text = README.read_text()
    return text[text.index(begin) : text.index(end)]


def test_the_readme_lists_every_served_task_by_id_and_short_name_and_every_refused_id():
    table = _between("<!-- tasks:begin -->", "<!-- tasks:end -->")
    rows = re.findall(r"^\| (MiniGrid-\S+) \| `([^`]+)` \| (\w+) \| ([^|]+) \|", table, flags=re.M)
    assert [(env_id, name, family) for env_id, name, family, _ in rows] == [
        (TASKS[t].env_id, t, TASKS[t].family) for t in task_names("minigrid")
    ]
    assert all(re.fullmatch(r"[~>]?[\d,]+", layouts.strip()) for *_, layouts in rows)
    assert re.findall(r"^- (MiniGrid-\S+): ", table, flags=re.M) == list(REFUSED)
    assert len(rows) >= 40


def _dp_serves(task: str) -> bool:
    try:
        DPExpert(task)
    except BadInputError:
        return False
    return True


def test_the_readme_lists_every_babyai_level_with_the_experts_that_serve_it():
    table = _between("<!-- babyai:begin -->", "<!-- babyai:end -->")
    rows = re.findall(r"^\| (BabyAI-\S+) \| `([^`]+)` \| ([^|]+) \|", table, flags=re.M)
    levels = task_names("babyai")
    assert [(env_id, name) for env_id, name, _ in rows] == [(TASKS[t].env_id, t) for t in levels]
    for (env_id, _, served), task in zip(rows, levels, strict=True):
        expected = (["bot"] if env_id not in BOT_REFUSED else []) + (["dp"] if _dp_serves(task) else [])
        assert served.strip() == (", ".join(expected) or "none"), env_id
    assert re.findall(r"^- (BabyAI-\S+): ", table, flags=re.M) == list(BOT_REFUSED) + list(DP_REFUSED)
    assert len(rows) == 96
