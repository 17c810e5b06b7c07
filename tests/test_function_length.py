"""No function or method in the library spans more than 60 lines (issue #13): long ones are split into
named steps."""

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("pomdp_datasets", "collect", "policies", "eval", "methods", "cards", "pomdp_cli.py")
MAX_LINES = 60

# Functions still over the limit, by "path:qualified name"; each is a TODO for its file's owner. Remove an
# entry once its function is split (the test fails on an entry that no longer needs to be here).
ALLOWED: frozenset[str] = frozenset()


def library_files() -> list[Path]:
    files = []
    for name in PACKAGES:
        path = ROOT / name
        files.extend([path] if path.is_file() else sorted(path.rglob("*.py")))
    return files


def function_lengths(path: Path) -> dict[str, int]:
    """``qualified name -> lines`` (``def`` line to last line) of every function and method in ``path``."""
    lengths: dict[str, int] = {}

    def visit(node: ast.AST, prefix: str) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef):
                name = f"{prefix}{child.name}"
                if not isinstance(child, ast.ClassDef):
                    lengths[name] = child.end_lineno - child.lineno + 1
                visit(child, f"{name}.")
            else:
                visit(child, prefix)

    visit(ast.parse(path.read_text(), filename=str(path)), "")
    return lengths


def long_functions() -> dict[str, int]:
    found = {}
    for path in library_files():
        for name, lines in function_lengths(path).items():
            if lines > MAX_LINES:
                found[f"{path.relative_to(ROOT).as_posix()}:{name}"] = lines
    return found


def test_the_walk_finds_the_library():
    assert len(library_files()) > 50
    assert function_lengths(ROOT / "methods" / "ppo" / "rollouts.py")["Rollouts.collect"] > 1


def test_no_function_is_longer_than_60_lines():
    found = long_functions()
    new = {name: lines for name, lines in found.items() if name not in ALLOWED}
    assert not new, "split these into named steps:\n" + "\n".join(
        f"  {name}: {lines} lines" for name, lines in sorted(new.items())
    )
    assert not ALLOWED - set(found), (
        f"no longer over the limit, drop from ALLOWED: {sorted(ALLOWED - set(found))}"
    )
