"""No label outside the label record: a small benchmark's bytes and file names carry no class word.

The labels of a trial live in its ``tactilecli.object`` metadata record and nowhere else: not in
the trial id or the file name, not in the container's family name, not in any string of any
message. Numeric arrays (audio bytes, floats) carry numbers, not words, so their values are not
read as text; every other byte is.
"""

from __future__ import annotations

import json
import re
import struct
from pathlib import Path

import numpy as np
import pytest
from backports import zstd
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

import tactilecli.scenes.benchmark as bench_mod
from tactilecli.labels import AXIS_CLASSES
from tactilecli.world.catalogue import containers, plan_trials

MAGIC = b"\x89MCAP0\r\n"
OP_SCHEMA, OP_CHUNK, OP_METADATA = 0x03, 0x06, 0x0C


def class_words() -> set[str]:
    words = {v for values in AXIS_CLASSES.values() for v in values}
    words |= {cid.split("-")[0] for cid in containers()}  # container families: jar, can, tin, ...
    return words


def _pattern(words: set[str]) -> re.Pattern[bytes]:
    alt = "|".join(sorted(map(re.escape, words), key=len, reverse=True))
    return re.compile(rb"(?<![a-z])(" + alt.encode() + rb")(?![a-z])", re.IGNORECASE)


WORDS = _pattern(class_words())
LONG_WORDS = re.compile("|".join(w for w in class_words() if len(w) >= 5).encode(), re.IGNORECASE)


def _records(data: bytes) -> list[tuple[int, bytes]]:
    """Every record of an MCAP file, chunks decompressed: (opcode, body)."""
    out: list[tuple[int, bytes]] = []
    i = 0
    while i + 9 <= len(data):
        op, n = struct.unpack_from("<BQ", data, i)
        body = data[i + 9:i + 9 + n]
        i += 9 + n
        if op == OP_CHUNK:
            k = 28
            (clen,) = struct.unpack_from("<I", body, k)
            compression = body[k + 4:k + 4 + clen].decode()
            k += 4 + clen
            (rlen,) = struct.unpack_from("<Q", body, k)
            raw = body[k + 8:k + 8 + rlen]
            inner = zstd.decompress(raw) if compression == "zstd" else raw
            out.extend(_records(inner))
        else:
            out.append((op, body))
    return out


def _metadata_name(body: bytes) -> str:
    (n,) = struct.unpack_from("<I", body, 0)
    return body[4:4 + n].decode()


def _strings(value: object):  # type: ignore[no-untyped-def]
    """Every string inside a decoded ROS message (numeric arrays are numbers, not text)."""
    if isinstance(value, str):
        yield value
    elif isinstance(value, (list, tuple)):
        for v in value:
            if not isinstance(v, (int, float)):
                yield from _strings(v)
    elif hasattr(value, "__slots__"):
        for name in value.__slots__:
            yield from _strings(getattr(value, name))


def scan_recording(path: Path, schemas: set[bytes]) -> list[str]:
    """Class words found in ``path`` outside its ``tactilecli.object`` record.

    Schema records (the ROS message definitions, whose comments say "empty") are collected in
    ``schemas`` instead: the caller checks they are the same in every trial, so they cannot
    carry a label."""
    data = path.read_bytes()
    assert data.startswith(MAGIC)
    hits: list[str] = []
    object_records = 0
    for op, body in _records(data[len(MAGIC):]):
        if op == OP_METADATA and _metadata_name(body) == "tactilecli.object":
            object_records += 1
            assert WORDS.search(body), "the label record holds the labels"
            continue
        if op == OP_SCHEMA:
            schemas.add(body)
            continue
        # long class words: every byte of every record, numeric payloads included
        hits += [f"record 0x{op:02x}: {m.group().decode('latin-1')}" for m in LONG_WORDS.finditer(body)]
        if op != 0x05:  # everything but message payloads is text and lengths: read it all as text
            hits += [f"record 0x{op:02x}: {m.group().decode('latin-1')}" for m in WORDS.finditer(body)]
    assert object_records == 1
    with path.open("rb") as f:
        for _schema, channel, _message, decoded in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages():
            for text in _strings(decoded):
                hits += [f"{channel.topic}: {m.group().decode()}" for m in WORDS.finditer(text.encode())]
            if channel.topic == "/franka/joint_states":
                # the Franka Hand reports no finger force
                assert decoded.name[-1] == "fr3_finger_joint1" and decoded.effort[-1] == 0.0
    return hits


def test_scanner_finds_planted_words() -> None:
    """The scan is not vacuous: the old trial-id form and a family name are found."""
    assert WORDS.findall(b"train-jar-01-liquid-half-00") and WORDS.findall(b"/unseen/tub-12.mcap")
    assert not WORDS.findall(b"train-3fa2b1c09d fr3_finger_joint1 scan continue canister")


@pytest.mark.slow
def test_benchmark_carries_no_label_outside_the_label_record(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    full = plan_trials("small")
    subset = []
    fam: set[str] = set()
    for p in full:  # one training trial per container family, one seen and one unseen trial
        f = p.obj.object_id.split("-")[0]
        if p.split == "train" and f not in fam and p.obj.content != "empty":
            fam.add(f)
            subset.append(p)
    subset += [next(p for p in full if p.split == s and p.obj.content == "liquid") for s in ("seen", "unseen")]
    monkeypatch.setattr(bench_mod, "plan_trials", lambda preset, seed=0: subset)
    manifest = bench_mod.build_benchmark(tmp_path / "b", preset="small", jobs=1)
    root = manifest.parent
    names = [str(p.relative_to(root)) for p in root.rglob("*")]
    assert len([n for n in names if n.endswith(".mcap")]) == len(subset) >= 7
    assert not [n for n in names if WORDS.search(n.encode())]
    assert not WORDS.search(manifest.read_bytes())
    for rel in json.loads(manifest.read_text())["splits"]["train"]:
        assert (root / rel).exists()
    schema_sets = []
    for path in sorted(root.rglob("*.mcap")):
        schemas: set[bytes] = set()
        hits = scan_recording(path, schemas)
        assert not hits, f"{path.name}: {hits[:10]}"
        schema_sets.append(schemas)
    assert schema_sets[0] and all(s == schema_sets[0] for s in schema_sets)  # label-independent


def test_trial_ids_are_neutral_and_unique() -> None:
    plans = plan_trials("paper")
    ids = [p.trial_id for p in plans]
    assert len(set(ids)) == len(ids)
    assert not [t for t in ids if WORDS.search(t.encode())]
    assert all(re.fullmatch(r"(train|seen|unseen)-[0-9a-f]{10}", t) for t in ids)
    assert np.unique([p.seed for p in plans]).size == len(plans)
