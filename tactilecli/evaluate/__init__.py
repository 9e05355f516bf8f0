"""Metrics, decoding (vocabularies, streaming, EP subsets), embeddings, experiment suites."""

from __future__ import annotations

import importlib
from typing import Any

# Lazy re-exports (as in tactilecli.policy): importing the package, or one light submodule of it,
# does not import torch until a name that needs it is used.
_EXPORTS: dict[str, str] = {
    "SUITES": "tactilecli.evaluate.experiment",
    "decode": "tactilecli.evaluate.inference",
    "embed": "tactilecli.evaluate.inference",
    "evaluate": "tactilecli.evaluate.inference",
    "parse_seeds": "tactilecli.evaluate.experiment",
    "run_experiment": "tactilecli.evaluate.experiment",
    "run_suites": "tactilecli.evaluate.experiment",
    "summarise": "tactilecli.evaluate.experiment",
    "table_markdown": "tactilecli.evaluate.experiment",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(importlib.import_module(module), name)
