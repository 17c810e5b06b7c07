"""Packages whose public names load their modules on first use, so that importing the package (for a
command's ``--help``) does not import torch or lerobot."""

import importlib
from collections.abc import Callable, Mapping


def lazy_attributes(package: str, where: Mapping[str, str]) -> Callable[[str], object]:
    """A module-level ``__getattr__`` for ``package``: name ``n`` is ``where[n]``'s (a module relative to
    ``package``, e.g. ``".loop"``), imported when ``n`` is first asked for.

    Raises (from the returned function):
        AttributeError: For a name ``where`` does not hold, as a module without it would.
    """

    def __getattr__(name: str) -> object:
        if name in where:
            return getattr(importlib.import_module(where[name], package), name)
        raise AttributeError(f"module {package!r} has no attribute {name!r}")

    return __getattr__
