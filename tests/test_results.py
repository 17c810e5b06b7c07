"""results/ holds claims: each folder a README for a reader, listed in results/README.md, and scripts that
call only the public CLI (shell) or the documented API (Python)."""

import ast
import re
import subprocess
from pathlib import Path

import pytest

RESULTS = Path(__file__).resolve().parent.parent / "results"
PROJECT = ("pomdp_datasets", "collect", "policies", "eval", "methods", "pomdp_cli")
# The documented functions a results script may import (README.md, the modules' docstrings).
PUBLIC = {"eval.curves"}
MAX_README_LINES = 150
FOLDERS = sorted(p for p in RESULTS.iterdir() if p.is_dir())
PY = sorted(RESULTS.rglob("*.py"))
SH = sorted(RESULTS.rglob("*.sh"))


def imported(path: Path) -> set[str]:
    names = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            names |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module)
    return names


@pytest.mark.parametrize("folder", FOLDERS, ids=lambda p: p.name)
def test_every_folder_is_a_short_claim_listed_in_the_index(folder):
    readme = folder / "README.md"
    assert readme.is_file(), f"{folder.name} has no README.md"
    lines = len(readme.read_text().splitlines())
    assert lines <= MAX_README_LINES, f"{folder.name}/README.md is {lines} lines (at most {MAX_README_LINES})"
    assert f"]({folder.name}/)" in (RESULTS / "README.md").read_text(), (
        f"results/README.md lacks {folder.name}"
    )


@pytest.mark.parametrize("path", PY, ids=lambda p: str(p.relative_to(RESULTS)))
def test_python_scripts_import_only_the_documented_api(path):
    ours = {name for name in imported(path) if name.split(".")[0] in PROJECT}
    assert ours <= PUBLIC, f"{path.relative_to(RESULTS)} imports {sorted(ours - PUBLIC)}, not public API"


@pytest.mark.parametrize("path", SH, ids=lambda p: str(p.relative_to(RESULTS)))
def test_shell_scripts_parse_and_call_only_the_cli(path):
    subprocess.run(["bash", "-n", str(path)], check=True)
    for called in re.findall(r"\.venv/bin/(\S+)(?:\s+(\S+))?", path.read_text()):
        program, argument = called
        if program == "python":
            assert argument.startswith("results/"), f"{path.name} runs python on {argument}"
        else:
            assert program in ("pomdp", "collect"), f"{path.name} calls .venv/bin/{program}"


def test_the_index_names_no_missing_folder():
    linked = set(re.findall(r"\]\(([\w.-]+)/\)", (RESULTS / "README.md").read_text()))
    assert linked <= {p.name for p in FOLDERS}, (
        f"results/README.md links missing {linked - {p.name for p in FOLDERS}}"
    )
