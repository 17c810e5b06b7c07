"""The policy config fields a user may set (``--policy-arg KEY=VALUE``), read from the config classes'
source without importing them.

The configs subclass LeRobot's ``PreTrainedConfig``, and importing LeRobot's configs imports torch
(~2 s): too slow for ``--help``. So the fields are read from the classes' syntax tree, following their
bases inside this package; ``tests/policies/test_keys.py`` checks the result against the imported classes.
"""

import ast
import contextlib
import functools
import importlib
import json
from pathlib import Path

PACKAGE_ROOT = Path(__file__).resolve().parent
ENCODER_CLASSES = {
    "single": "SingleConfig",
    "framestack": "FramestackConfig",
    "lstm": "LstmConfig",
    "transformer": "TransformerConfig",
}
# Fields that are config fields but not settings: training finds the belief targets and the mission
# vocabulary from the data, and nothing may be normalized (the config refuses any other mapping).
NOT_SETTINGS = (
    "belief_targets",
    "belief.targets",
    "belief.grid",
    "mission.vocabulary",
    "normalization_mapping",
)
# How a default of None is shown: the config fills it in per encoder (its docstring says how).
PER_ENCODER = "auto"
# Modules whose names a default may be computed from (light, and below this package).
DEFAULT_SOURCES = ("pomdp_datasets.",)


def _module_tree(module: str) -> ast.Module | None:
    """The syntax tree of ``policies.X.Y``'s file; None for a module outside this package."""
    if module != "policies" and not module.startswith("policies."):
        return None
    path = PACKAGE_ROOT.joinpath(*module.split(".")[1:]).with_suffix(".py")
    return ast.parse(path.read_text()) if path.is_file() else None


def _resolve(module: str, name: str) -> tuple[str, ast.ClassDef] | None:
    """``(module, class node)`` of the class ``name`` as ``module`` sees it (defined or imported there)."""
    tree = _module_tree(module)
    if tree is None:
        return None
    for node in tree.body:
        if isinstance(node, ast.ClassDef) and node.name == name:
            return module, node
        if isinstance(node, ast.ImportFrom) and any(alias.name == name for alias in node.names):
            source = node.module or ""
            if node.level:  # a relative import: from the importing module's package
                base = module.rsplit(".", node.level)[0]
                source = f"{base}.{source}" if source else base
            return _resolve(source, name)
    return None


def _default_text(node: ast.expr, module: str) -> str:
    """A field's default as a user writes it after ``KEY=``: JSON for numbers, booleans and None."""
    try:
        value = ast.literal_eval(node)
    except ValueError:
        value = _computed(node, module)
    if isinstance(value, str):
        return value
    if value is None:
        return PER_ENCODER
    try:
        return json.dumps(value)
    except TypeError:
        return ast.unparse(node)


def _computed(node: ast.expr, module: str):
    """A default such as ``float(FPS)`` or ``OBJECT_FACTS[0]``: evaluated with its module's own literal
    constants and the names it imports from the light modules of ``DEFAULT_SOURCES``; its source text
    when that is not enough."""
    names: dict = {"float": float, "int": int}
    for statement in _module_tree(module).body:
        if isinstance(statement, ast.Assign) and len(statement.targets) == 1:
            target = statement.targets[0]
            with contextlib.suppress(ValueError, SyntaxError):
                if isinstance(target, ast.Name):
                    names[target.id] = ast.literal_eval(statement.value)
        elif isinstance(statement, ast.ImportFrom) and (statement.module or "").startswith(DEFAULT_SOURCES):
            imported = importlib.import_module(statement.module)
            names.update(
                {alias.asname or alias.name: getattr(imported, alias.name) for alias in statement.names}
            )
    try:
        return eval(compile(ast.Expression(node), module, "eval"), {"__builtins__": {}}, names)
    except Exception:  # noqa: BLE001  (whatever it is, the source text is shown instead)
        return ast.unparse(node)


def _class_fields(module: str, node: ast.ClassDef, prefix: str = "") -> dict[str, str]:
    """``name -> default text`` of a dataclass's fields, its bases' (inside this package) first; a
    sub-config field (``belief: BeliefConfig = field(default_factory=BeliefConfig)``) gives its own
    fields as ``belief.NAME``, as ``--policy-arg`` takes them."""
    found: dict[str, str] = {}
    for base in node.bases:
        if isinstance(base, ast.Name) and (resolved := _resolve(module, base.id)) is not None:
            found.update(_class_fields(*resolved, prefix=prefix))
    for statement in node.body:
        if not (isinstance(statement, ast.AnnAssign) and isinstance(statement.target, ast.Name)):
            continue
        if "ClassVar" in ast.unparse(statement.annotation) or statement.value is None:
            continue
        name, value = prefix + statement.target.id, statement.value
        if name in NOT_SETTINGS:
            continue
        if isinstance(value, ast.Call) and ast.unparse(value.func) == "field":
            factory = next((k.value for k in value.keywords if k.arg == "default_factory"), None)
            default = next((k.value for k in value.keywords if k.arg == "default"), None)
            sub = _resolve(module, factory.id) if isinstance(factory, ast.Name) else None
            if sub is not None:  # a sub-config of this package
                found.update(_class_fields(*sub, prefix=f"{name}."))
                continue
            text = _default_text(default, module) if default is not None else None
            found[name] = text or f"{ast.unparse(factory)}()"
        else:
            found[name] = _default_text(value, module)
    return found


@functools.cache
def policy_keys() -> dict[str, dict[str, str]]:
    """``encoder -> {field: default}``: every field ``--policy-arg`` may set for that encoder."""
    keys = {}
    for encoder, class_name in ENCODER_CLASSES.items():
        module = f"policies.{encoder}.configuration_{encoder}"
        keys[encoder] = _class_fields(*_resolve(module, class_name))
    return keys


def policy_keys_help(encoders: tuple[str, ...] = tuple(ENCODER_CLASSES)) -> str:
    """The ``--policy-arg`` keys of ``encoders`` and their defaults, as a help epilog: the keys every one
    of them has on one block, then each encoder's own (or own defaults)."""
    keys = {encoder: policy_keys()[encoder] for encoder in encoders}
    shared = {
        key: value
        for key, value in keys[encoders[0]].items()
        if all(keys[other].get(key) == value for other in encoders)
    }
    lines = [
        "--policy-arg KEY=VALUE keys, with the policy config's own defaults (auto: set per encoder; a flag",
        "of the command, such as --belief-weight or --lr, sets its field itself):",
    ]
    title = "every encoder" if len(encoders) > 1 else encoders[0]
    lines += _wrapped(title, shared)
    for encoder in encoders if len(encoders) > 1 else ():
        own = {key: value for key, value in keys[encoder].items() if key not in shared}
        if own:
            lines += _wrapped(encoder, own)
    return "\n".join(lines)


def _wrapped(title: str, keys: dict[str, str], width: int = 100) -> list[str]:
    lines, line = [], f"  {title}:"
    for key, value in keys.items():
        item = f" {key}={value}"
        if len(line) + len(item) > width:
            lines.append(line)
            line = "   "
        line += item
    return [*lines, line]
