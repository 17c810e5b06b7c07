"""Command-line options generated from a run config dataclass, so that each default, choice and help text
is written once: on the field.

A field ``epochs: int = 20`` and an attribute docstring below it becomes ``--epochs EPOCHS`` with that help
and ``(default 20)``. The help is for a user, not a programmer: reST markup goes, and an unset default
(None, empty) is not shown, so the docstring of an optional field says what happens when it is not
given, in words (``(default: 256 windows or 32 episodes)``), never ``None: ...``. ``bool`` fields
become ``--flag`` (default False) or ``--flag/--no-flag``; ``tuple[...]`` fields take a comma list;
``dict`` fields take repeatable ``KEY=VALUE``; a class attribute ``CHOICES = {"field": (...)}`` gives a
field its choices. The command may rename a flag (``flags={"total_timesteps": "--steps"}``). Values are
parsed here; ranges are the config's own ``__post_init__`` business, so a bad value fails when the
config is built, before any work.

Why a generator of our own and not draccus (which lerobot brings): our flags are argparse subcommands of
one ``pomdp`` command with one-line errors, and several keep their established short names (``--lr``,
``--steps``, ``--policy-arg``); draccus would replace the parser and spell every field ``--field_name``.
"""

import argparse
import ast
import dataclasses
import inspect
import json
import re
import textwrap
import types
import typing
from collections.abc import Mapping, Sequence
from functools import cache

from pomdp_datasets.cliutil import key_value, positive_int


def _attributes_section(doc: str) -> dict[str, str]:
    """``name: text`` entries of a Google-style ``Attributes:`` section, each joined into one line."""
    entries: dict[str, str] = {}
    lines = doc.split("\n")
    if "Attributes:" not in [line.strip() for line in lines]:
        return entries
    start = [line.strip() for line in lines].index("Attributes:") + 1
    current = None
    for line in lines[start:]:
        if not line.strip():
            break
        head, sep, text = line.strip().partition(": ")
        if sep and line.startswith(" " * 4) and not line.startswith(" " * 8) and head.isidentifier():
            current = head
            entries[current] = text
        elif current is not None:
            entries[current] += " " + line.strip()
    return entries


@cache
def field_docs(cls: type) -> dict[str, str]:
    """Each field's help: its attribute docstring (first paragraph), else its entry in the class
    docstring's ``Attributes:`` section; over the dataclass and its bases, one line each."""
    docs: dict[str, str] = {}
    for klass in reversed(cls.__mro__):
        if not dataclasses.is_dataclass(klass):
            continue
        docs.update(_attributes_section(inspect.cleandoc(klass.__doc__ or "")))
        try:
            source = textwrap.dedent(inspect.getsource(klass))
        except (OSError, TypeError):
            continue
        body = ast.parse(source).body[0].body
        for node, after in zip(body, body[1:], strict=False):
            is_doc = isinstance(after, ast.Expr) and isinstance(getattr(after, "value", None), ast.Constant)
            if isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name) and is_doc:
                text = str(after.value.value).strip().split("\n\n")[0]
                docs[node.target.id] = " ".join(text.split())
    return docs


def _comma_list(item: type):
    def parse(text: str) -> tuple:
        try:
            return tuple(item(v) for v in text.split(",") if v.strip())
        except ValueError:
            raise argparse.ArgumentTypeError(f"invalid comma list {text!r}") from None

    parse.__name__ = f"comma list of {item.__name__}"
    return parse


def _number(kind: type):
    if kind is int:
        return positive_int
    if kind is float:

        def parse(text: str) -> float:
            try:
                return float(text)
            except ValueError:
                raise argparse.ArgumentTypeError(f"invalid number {text!r}") from None

        return parse
    return kind


def _strip_optional(hint) -> tuple[object, bool]:
    if typing.get_origin(hint) in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(hint) if a is not type(None)]
        if len(args) == 1:
            return args[0], True
    return hint, False


def add_config_arguments(
    parser: argparse.ArgumentParser,
    cls: type,
    *,
    flags: Mapping[str, str] | None = None,
    skip: Sequence[str] = (),
    required: Sequence[str] = (),
    parsers: Mapping[str, tuple] | None = None,
) -> None:
    """Add one option per field of dataclass ``cls`` (module docstring); ``skip`` leaves fields out;
    ``parsers`` gives a field its own ``(parse, METAVAR)`` (e.g. ``--shard I/N``), ``(parse, METAVAR,
    "+")`` for a tuple field given as several values (``--encoders lstm transformer``), or ``(parse,
    METAVAR, "?", CONST)`` for a flag whose value may be left out (``--ray [ADDRESS]``)."""
    flags, parsers = dict(flags or {}), dict(parsers or {})
    docs, hints = field_docs(cls), typing.get_type_hints(cls)
    choices = getattr(cls, "CHOICES", {})
    for f in dataclasses.fields(cls):
        if f.name in skip or not f.init:
            continue
        flag = flags.get(f.name, "--" + f.name.replace("_", "-"))
        kwargs, notes = _option(f, hints[f.name], flag, parsers)
        if f.name in choices:
            kwargs["choices"] = tuple(choices[f.name])
            if f.name not in parsers:  # argparse then shows the choices, {a,b}, as the metavar
                kwargs.pop("metavar", None)
            notes.insert(0, f"one of {', '.join(map(str, choices[f.name]))}")
        has_default = f.default is not dataclasses.MISSING or f.default_factory is not dataclasses.MISSING
        if f.name in required or not has_default:
            kwargs["required"] = True
            kwargs.pop("default", None)
            notes = [n for n in notes if not n.startswith("default")] + ["required"]
        text = readable(docs.get(f.name, ""))
        kwargs["help"] = (f"{text} ({'; '.join(notes)})" if notes else text).replace("%", "%%")
        parser.add_argument(flag, **kwargs)


def _option(f: dataclasses.Field, hint, flag: str, parsers: Mapping[str, tuple]) -> tuple[dict, list[str]]:
    """``add_argument``'s keywords for field ``f`` and the notes its help ends with (its default)."""
    hint, _ = _strip_optional(hint)
    default = f.default if f.default is not dataclasses.MISSING else None
    if f.default_factory is not dataclasses.MISSING:
        default = f.default_factory()
    kwargs: dict = {"dest": f.name, "metavar": flag.removeprefix("--").replace("-", "_").upper()}
    origin = typing.get_origin(hint)
    if f.name in parsers:
        parse, metavar, *nargs = parsers[f.name]
        kwargs.update(type=parse, metavar=metavar, default=default)
        if nargs:
            kwargs["nargs"] = nargs[0]
        if len(nargs) > 1:  # ("?", CONST): the flag alone stands for CONST
            kwargs["const"] = nargs[1]
        return kwargs, _default_note(default)
    if hint is bool:
        kwargs.pop("metavar")
        kwargs["action"] = argparse.BooleanOptionalAction if default else "store_true"
        kwargs["default"] = bool(default)
        return kwargs, []
    if origin is dict or hint is dict:
        kwargs.update(type=key_value, action="append", default=[], metavar="KEY=VALUE")
        return kwargs, ["repeatable", *_default_note(default)]
    if origin is tuple:
        item = typing.get_args(hint)[0]
        kwargs.update(type=_comma_list(_number(item)), metavar="A,B,...", default=default)
        return kwargs, _default_note(default, ",")
    kwargs.update(type=_number(hint), default=default)
    return kwargs, _default_note(default)


def _default_note(default, separator: str = " ") -> list[str]:
    """``["default X"]`` as a user would type X; nothing for an unset default (None, empty): the field's
    help says what happens then."""
    if default is None or (isinstance(default, tuple | list | dict) and not default):
        return []
    if isinstance(default, dict):
        return ["default " + " ".join(f"{key}={json.dumps(value)}" for key, value in default.items())]
    if isinstance(default, tuple | list):
        return [f"default {separator.join(map(str, default))}"]
    if isinstance(default, bool):
        return [f"default {str(default).lower()}"]
    return [f"default {default}"]


# Sphinx cross-references (``:mod:`a.b```, ``:class:`~a.B```) read as code in a terminal: a parenthesis
# holding only references goes, and an inline one keeps its last name.
_REFERENCE_ONLY = re.compile(r"\s*\((?::[a-z]+:`[^`]+`[,\s]*)+\)")
_REFERENCE = re.compile(r":[a-z]+:`~?(?:[\w.]+\.)?([\w]+)(?:\(\))?`")


def readable(text: str) -> str:
    """A field docstring as help text: no reST markup, no trailing period."""
    text = _REFERENCE_ONLY.sub("", text)
    text = _REFERENCE.sub(r"\1", text)
    return text.replace("``", "").rstrip(".")


def config_from_args(cls: type, args: argparse.Namespace, *, skip: Sequence[str] = (), **given):
    """Build ``cls`` from the parsed options of :func:`add_config_arguments` (the same ``skip``; ``given``
    wins)."""
    values = {}
    for f in dataclasses.fields(cls):
        if f.name in given or f.name in skip or not f.init or not hasattr(args, f.name):
            continue
        value = getattr(args, f.name)
        hint, _ = _strip_optional(typing.get_type_hints(cls)[f.name])
        if typing.get_origin(hint) is dict or hint is dict:
            value = dict(value)
        elif typing.get_origin(hint) is tuple and isinstance(value, list):
            value = tuple(value)
        values[f.name] = value
    return cls(**values, **given)
