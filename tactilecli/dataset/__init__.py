"""tactilecli.dataset: recordings -> aligned streams -> windows -> features -> the store.

Names are imported lazily: ``ingest`` pulls in torch and librosa, the store pulls in pandas,
and a worker process should pay only for what it uses.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from tactilecli.dataset.build import ingest
    from tactilecli.dataset.store import Dataset, open_dataset, read_manifest, write_store

__all__ = ["Dataset", "ingest", "open_dataset", "read_manifest", "write_store"]

_WHERE = {
    "ingest": "tactilecli.dataset.build",
    "Dataset": "tactilecli.dataset.store",
    "open_dataset": "tactilecli.dataset.store",
    "read_manifest": "tactilecli.dataset.store",
    "write_store": "tactilecli.dataset.store",
}


def __getattr__(name: str) -> Any:
    if name in _WHERE:
        import importlib

        return getattr(importlib.import_module(_WHERE[name]), name)
    raise AttributeError(f"module 'tactilecli.dataset' has no attribute {name!r}")
