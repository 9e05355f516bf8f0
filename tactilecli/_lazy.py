"""Lazy re-exports for a package ``__init__``: a name is imported from its module on first use.

Importing a package (the CLI does, for ``--help``), or one light submodule of it, then does not
import torch until a name that needs it is used::

    __all__, __getattr__ = lazy_exports(__name__, {"train_rep": "tactilecli.train.loop"})
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping
from typing import Any

__all__ = ["lazy_exports"]


def lazy_exports(package: str, exports: Mapping[str, str]) -> tuple[list[str], Callable[[str], Any]]:
    """``(__all__, __getattr__)`` for ``package``: each name in ``exports`` comes from its module."""
    table = dict(exports)

    def __getattr__(name: str) -> Any:
        module = table.get(name)
        if module is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        return getattr(importlib.import_module(module), name)

    return sorted(table), __getattr__
