"""The README's task table (written by ``benchmarks/task_table.py``) lists exactly the registry's tasks."""

import re
from pathlib import Path

from collect.envs import REFUSED, TASKS

README = Path(__file__).resolve().parents[1] / "README.md"


def _table() -> str:
    text = README.read_text()
    return text[text.index("<!-- tasks:begin -->") : text.index("<!-- tasks:end -->")]


def test_the_readme_lists_every_served_task_by_id_and_short_name_and_every_refused_id():
    table = _table()
    rows = re.findall(r"^\| (MiniGrid-\S+) \| `([^`]+)` \| (\w+) \| ([^|]+) \|", table, flags=re.M)
    assert [(env_id, name, family) for env_id, name, family, _ in rows] == [
        (spec.env_id, spec.name, spec.family) for spec in TASKS.values()
    ]
    assert all(re.fullmatch(r"[~>]?[\d,]+", layouts.strip()) for *_, layouts in rows)
    assert re.findall(r"^- (MiniGrid-\S+): ", table, flags=re.M) == list(REFUSED)
    assert len(rows) >= 40
