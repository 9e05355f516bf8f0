"""tactilecli.dataset: recordings -> aligned streams -> windows -> features -> the store.

``ingest`` is imported lazily (it pulls in torch); ``open_dataset`` and ``write_store`` are light.
"""

from __future__ import annotations

from typing import Any

from tactilecli.dataset.store import Dataset, open_dataset, read_manifest, write_store

__all__ = ["Dataset", "ingest", "open_dataset", "read_manifest", "write_store"]


def __getattr__(name: str) -> Any:
    if name == "ingest":
        from tactilecli.dataset.build import ingest

        return ingest
    raise AttributeError(f"module 'tactilecli.dataset' has no attribute {name!r}")
