"""The packaged schemas (tactilecli/schemas/): every file is there and well formed, found through
importlib.resources, and a missing one is one line of the caller's error class, never a skip."""

from __future__ import annotations

from importlib.resources import files
from pathlib import Path

import jsonschema
import numpy as np
import pandas as pd
import pytest

import tactilecli.dataset.store as store
import tactilecli.schemas as schemas
from tactilecli.errors import DatasetError, TactileError
from tactilecli.schemas import SCHEMA_NAMES, load_schema, msg_definition, read_text


def test_every_schema_is_packaged_and_a_valid_draft_2020_12_schema() -> None:
    on_disk = sorted(p.name for p in Path(str(files("tactilecli.schemas"))).glob("*.schema.json"))
    assert on_disk == sorted(f"{n}.schema.json" for n in SCHEMA_NAMES)
    for name in SCHEMA_NAMES:
        doc = load_schema(name)
        jsonschema.Draft202012Validator.check_schema(doc)
        assert doc["$id"].endswith(f"/{name}.schema.json")
        assert load_schema(f"{name}.schema.json") == doc


def test_the_ros_message_package_is_packaged() -> None:
    assert "<name>tactilecli_msgs</name>" in read_text("tactilecli_msgs/package.xml")
    assert "string ep" in msg_definition("tactilecli_msgs/msg/EpEvent")


def test_a_missing_schema_is_an_error_of_the_callers_class() -> None:
    with pytest.raises(TactileError, match=r"no-such\.schema\.json: not found in the installed tactilecli package"):
        load_schema("no-such")
    with pytest.raises(DatasetError, match=r"tactilecli_msgs/msg/Nope\.msg: not found"):
        msg_definition("tactilecli_msgs/msg/Nope", error=DatasetError)


def _write(path: Path) -> Path:
    trials = pd.DataFrame([{"trial_id": "t0", "split": "train", "source": "t0.mcap", "sha256": "0" * 64,
                            "object_id": "o", "content": "empty", "fill": "empty", "material": "metal",
                            "rigidity": "rigid", "duration_s": 1.0, "n_windows": 2, "first_window": 0}])
    windows = pd.DataFrame([{"trial_id": "t0", "window_index": w, "start_s": 0.25 * w, "end_s": 0.25 * w + 0.5,
                             "ep": "shake", "ep_index": 0, "valid": True} for w in range(2)])
    arrays = {"mel": np.zeros((2, 1, 64, 69), np.float32), "wrench": np.zeros((2, 50, 6), np.float32),
              "velocity": np.zeros((2, 50, 3), np.float32)}
    stats = {"mel": {"mean": 0.0, "std": 1.0}, "wrench": {"mean": [0.0] * 6, "std": [1.0] * 6},
             "velocity": {"mean": [0.0] * 3, "std": [1.0] * 3}}
    return store.write_store(path, trials=trials, windows=windows, arrays=arrays, stats=stats)


def test_a_store_without_its_packaged_schema_is_refused_not_skipped(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    _write(tmp_path / "ds")
    store.read_manifest(tmp_path / "ds")  # validated against the packaged schema

    class Missing:  # what importlib.resources gives for a file the installation lacks
        def joinpath(self, *parts: str) -> Missing:
            return self

        def is_file(self) -> bool:
            return False

    monkeypatch.setattr(schemas, "files", lambda _: Missing())
    with pytest.raises(DatasetError, match=r"dataset-manifest\.schema\.json: not found in the installed tactilecli package"):
        store.read_manifest(tmp_path / "ds")
    with pytest.raises(DatasetError, match="dataset-manifest.schema.json: not found"):
        _write(tmp_path / "ds2")
    assert not (tmp_path / "ds2").exists()
