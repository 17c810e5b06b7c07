"""The layer order, walked over every import of every module (module level and inside functions).

Lowest first: ``cards`` (templates) and ``pomdp_datasets`` (the ground) <- ``collect`` | ``policies``
(siblings: neither imports the other) <- ``eval`` <- ``methods`` <- ``pomdp_cli``. A module may import its
own package and anything below it, nothing beside or above.
"""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
LAYERS = {
    "cards": 0,
    "pomdp_datasets": 1,
    "collect": 2,
    "policies": 2,
    "eval": 3,
    "methods": 4,
    "pomdp_cli": 5,
}


def modules() -> list[Path]:
    files = [ROOT / "pomdp_cli.py"]
    for package in LAYERS:
        if (ROOT / package).is_dir():
            files += sorted((ROOT / package).rglob("*.py"))
    return files


def imported(path: Path) -> list[tuple[int, str]]:
    """Every absolute module name ``path`` imports, relative imports resolved, with its line."""
    package = path.relative_to(ROOT).with_suffix("").parts
    names = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            names += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[: len(package) - node.level]
                module = ".".join([*base, *([node.module] if node.module else [])])
            else:
                module = node.module or ""
            names.append((node.lineno, module))
    return names


def back_edges(path: Path) -> list[str]:
    own = path.relative_to(ROOT).parts[0].removesuffix(".py")
    edges = []
    for line, name in imported(path):
        target = name.split(".")[0]
        if target == own or target not in LAYERS:
            continue
        if LAYERS[target] >= LAYERS[own]:
            edges.append(f"{path.relative_to(ROOT)}:{line} imports {name} ({own} -> {target})")
    return edges


def test_the_walk_sees_every_package_and_function_level_imports():
    seen = {path.relative_to(ROOT).parts[0] for path in modules()}
    assert seen == {*LAYERS} - {"pomdp_cli"} | {"pomdp_cli.py"}
    names = {name for path in modules() for _, name in imported(path)}
    assert "policies.train.loop" in names  # imported inside a function of methods/train_cli.py
    assert "methods.reproduce.study" in names  # a relative import (methods/reproduce/cli.py), resolved


@pytest.mark.parametrize("path", modules(), ids=lambda p: str(p.relative_to(ROOT)))
def test_no_module_imports_beside_or_above_its_layer(path):
    assert back_edges(path) == []


def test_a_back_edge_is_caught(tmp_path, monkeypatch):
    fake = tmp_path / "policies" / "train"
    fake.mkdir(parents=True)
    (fake / "hook.py").write_text(
        "from pomdp_datasets import schema\n\ndef f():\n    from eval.rollout import evaluate\n"
        "    from collect import envs\n    from ..common import batch\n"
    )
    monkeypatch.setattr(f"{__name__}.ROOT", tmp_path)
    assert back_edges(fake / "hook.py") == [
        "policies/train/hook.py:4 imports eval.rollout (policies -> eval)",
        "policies/train/hook.py:5 imports collect (policies -> collect)",
    ]
