"""jsonio: documents written atomically and read back, every read error one clear line."""

from __future__ import annotations

import dataclasses
import enum
import json
import math
from pathlib import Path

import numpy as np
import pytest

from tactilecli.errors import ConfigError, ModelError
from tactilecli.jsonio import atomic_path, read_doc, read_json, to_jsonable, write_json, write_text


def test_write_json_round_trips_into_a_new_folder(tmp_path: Path) -> None:
    path = tmp_path / "a" / "b" / "doc.json"
    assert write_json(path, {"kind": "x", "values": [1, 2.5, None]}) == path
    assert path.read_text(encoding="utf-8").endswith("}\n")
    assert read_json(path) == {"kind": "x", "values": [1, 2.5, None]}
    assert list(path.parent.iterdir()) == [path]


def test_sort_keys(tmp_path: Path) -> None:
    path = write_json(tmp_path / "d.json", {"b": 1, "a": 2}, sort_keys=True)
    assert list(json.loads(path.read_text())) == ["a", "b"]


def test_a_failed_write_keeps_the_old_file_and_leaves_no_partial(tmp_path: Path) -> None:
    path = write_json(tmp_path / "doc.json", {"v": 1})
    with pytest.raises(TypeError):
        write_json(path, {"v": object()})  # not serialisable: fails before anything is written
    with pytest.raises(RuntimeError, match="half"):
        with atomic_path(path) as tmp:
            tmp.write_text('{"v": ')  # half a document
            raise RuntimeError("half written")
    assert read_json(path) == {"v": 1}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["doc.json"]


def test_atomic_path_writes_under_a_partial_name_beside_the_target(tmp_path: Path) -> None:
    target = tmp_path / "t.bin"
    with atomic_path(target) as tmp:
        assert tmp.parent == tmp_path and tmp.name.startswith("t.bin.partial-")
        tmp.write_bytes(b"abc")
        assert not target.exists()
    assert target.read_bytes() == b"abc" and not tmp.exists()


def test_write_text_replaces(tmp_path: Path) -> None:
    path = write_text(tmp_path / "i.html", "one")
    write_text(path, "two\u00e9")
    assert path.read_text(encoding="utf-8") == "two\u00e9"


@pytest.mark.parametrize(
    ("content", "match"),
    [
        (None, r"x\.json: missing$"),
        (b"{not json", r"x\.json: not valid JSON \(line 1, column 2: "),
        (b"\xff\xfe\x00", r"x\.json: not a JSON file \(bytes at offset 0 are not UTF-8\)"),
    ],
)
def test_read_errors_are_one_line_of_the_callers_class(tmp_path: Path, content: bytes | None, match: str) -> None:
    path = tmp_path / "x.json"
    if content is not None:
        path.write_bytes(content)
    with pytest.raises(ConfigError, match=match):
        read_json(path)
    with pytest.raises(ModelError, match=match):
        read_json(path, error=ModelError)


def test_read_a_folder_is_cannot_read(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=r": cannot read \("):
        read_json(tmp_path)


def test_read_doc_checks_the_format_field(tmp_path: Path) -> None:
    good = write_json(tmp_path / "g.json", {"format": "tactilecli-x", "n": 1})
    assert read_doc(good, "tactilecli-x")["n"] == 1
    write_json(tmp_path / "k.json", {"kind": "eval"})
    assert read_doc(tmp_path / "k.json", "eval", field="kind") == {"kind": "eval"}
    write_json(tmp_path / "o.json", {"format": "other"})
    with pytest.raises(ModelError, match=r"o\.json: format 'other' \(expected 'tactilecli-x'\)$"):
        read_doc(tmp_path / "o.json", "tactilecli-x", error=ModelError)
    write_json(tmp_path / "l.json", [1, 2])
    with pytest.raises(ConfigError, match=r"l\.json: format 'list' \(expected 'tactilecli-x'\)$"):
        read_doc(tmp_path / "l.json", "tactilecli-x")
    with pytest.raises(ConfigError, match=r"k\.json: format None \(expected 'eval'\)$"):
        read_doc(tmp_path / "k.json", "eval")


class _Colour(enum.Enum):
    red = "r"


@dataclasses.dataclass
class _Point:
    x: np.float32
    where: Path


def test_to_jsonable_gives_plain_values() -> None:
    doc = {1: np.arange(3), "f": np.float64(0.5), "nan": float("nan"), "inf": np.float32("inf"), "t": (1, 2),
           "p": Path("/a/b"), "e": _Colour.red, "d": _Point(np.float32(1.5), Path("c")), "b": np.bool_(True)}
    out = to_jsonable(doc)
    assert out == {"1": [0, 1, 2], "f": 0.5, "nan": None, "inf": None, "t": [1, 2], "p": "/a/b", "e": "r",
                   "d": {"x": 1.5, "where": "c"}, "b": True}
    assert json.loads(json.dumps(out)) == out
    kept = to_jsonable({"m": np.array([np.nan, 1.0])}, keep_nan=True)
    assert math.isnan(kept["m"][0]) and kept["m"][1] == 1.0
