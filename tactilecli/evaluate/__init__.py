"""Metrics, decoding (vocabularies, streaming, EP subsets), embeddings, experiment suites."""

from __future__ import annotations

from tactilecli._lazy import lazy_exports

# Lazy re-exports (tactilecli._lazy): importing the package, or one light submodule of it, does not
# import torch until a name that needs it is used.
_EXPORTS: dict[str, str] = {
    "SUITES": "tactilecli.evaluate.experiment",
    "decode": "tactilecli.evaluate.inference",
    "embed": "tactilecli.evaluate.inference",
    "evaluate": "tactilecli.evaluate.inference",
    "merge_experiments": "tactilecli.evaluate.experiment",
    "run_experiment": "tactilecli.evaluate.experiment",
    "run_suites": "tactilecli.evaluate.experiment",
    "summarise": "tactilecli.evaluate.experiment",
    "table_markdown": "tactilecli.evaluate.experiment",
}

__all__, __getattr__ = lazy_exports(__name__, _EXPORTS)
