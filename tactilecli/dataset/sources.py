"""Finding recordings in what a user names, and fingerprinting them.

An INPUT is a recording file (``.mcap``, ``.bag`` or anything the reader recognises), a rosbag2
folder (it holds ``metadata.yaml``), a benchmark folder (it holds ``benchmark.json``, whose
splits are kept), or any other folder, searched recursively for all of these.
"""

from __future__ import annotations

import hashlib
import os
from dataclasses import dataclass
from pathlib import Path

from tactilecli.errors import DatasetError
from tactilecli.jsonio import read_doc

__all__ = ["Source", "discover", "sha256_of"]

RECORDING_SUFFIXES = (".mcap", ".bag")
BENCHMARK_FORMAT = "tactilecli-benchmark"


@dataclass(frozen=True)
class Source:
    """One recording to ingest; ``split`` None means "the caller's default".

    ``listed``: the split comes from a benchmark folder's ``benchmark.json`` (otherwise it is
    the caller's ``split`` argument).
    """

    path: Path
    split: str | None
    listed: bool = False


def _is_rosbag2(d: Path) -> bool:
    return (d / "metadata.yaml").is_file()


def _benchmark(d: Path, split: str | None) -> list[Source]:
    mfile = d / "benchmark.json"
    doc = read_doc(mfile, BENCHMARK_FORMAT, error=DatasetError)
    splits = doc.get("splits")
    if not isinstance(splits, dict) or not all(
        isinstance(k, str) and isinstance(v, list) and all(isinstance(p, str) for p in v) for k, v in splits.items()
    ):
        raise DatasetError(f"{mfile}: 'splits' must map split names to lists of relative paths")
    if split is not None and split not in splits:
        raise DatasetError(f"--split {split!r}: not in {mfile} (splits there: {', '.join(splits) or 'none'})")
    out: list[Source] = []
    for name, rels in splits.items():
        if split is not None and name != split:
            continue
        for rel in rels:
            p = (d / rel)
            if os.path.isabs(rel) or ".." in Path(rel).parts:
                raise DatasetError(f"{mfile}: split {name!r} path {rel!r} (expected a path inside the folder)")
            if not p.exists():
                raise DatasetError(f"{mfile}: split {name!r} lists {rel!r}, which does not exist")
            out.append(Source(p, name, listed=True))
    return out


def _search(d: Path, split: str | None) -> list[Source]:
    found: list[Source] = []
    for root, dirs, files in os.walk(d):
        rp = Path(root)
        if rp != d and _is_rosbag2(rp):
            found.append(Source(rp, split))
            dirs[:] = []
            continue
        if rp != d and (rp / "benchmark.json").is_file():
            found.extend(_benchmark(rp, split))
            dirs[:] = []
            continue
        dirs[:] = sorted(x for x in dirs if not x.startswith("."))
        for f in sorted(files):
            if f.lower().endswith(RECORDING_SUFFIXES) and not f.startswith("."):
                found.append(Source(rp / f, split))
    return found


def discover(inputs: list[str | Path], *, split: str | None = None) -> list[Source]:
    """All recordings named by ``inputs``, in a stable order, each once.

    ``split``: for a benchmark folder, ingest only that split; for anything else, the split name
    every trial gets.
    """
    if not inputs:
        raise DatasetError("no INPUT given (expected recording files or folders)")
    out: list[Source] = []
    seen: set[Path] = set()
    for item in inputs:
        p = Path(item)
        if not p.exists():
            raise DatasetError(f"{p}: no such file or folder")
        if p.is_dir():
            if (p / "benchmark.json").is_file():
                found = _benchmark(p, split)
            elif _is_rosbag2(p):
                found = [Source(p, split)]
            else:
                found = _search(p, split)
            if not found:
                raise DatasetError(
                    f"{p}: no recordings found (searched for .mcap and .bag files, rosbag2 folders, benchmark.json)"
                )
        else:
            found = [Source(p, split)]
        for s in found:
            key = s.path.resolve()
            if key in seen:
                continue
            seen.add(key)
            out.append(s)
    return out


def sha256_of(path: Path, *, block: int = 1 << 20) -> str:
    """sha256 of a file, or of a folder's files (relative names and contents, sorted)."""
    h = hashlib.sha256()
    try:
        if path.is_dir():
            for f in sorted(q for q in path.rglob("*") if q.is_file()):
                h.update(str(f.relative_to(path).as_posix()).encode() + b"\0")
                with open(f, "rb") as fh:
                    while chunk := fh.read(block):
                        h.update(chunk)
        else:
            with open(path, "rb") as fh:
                while chunk := fh.read(block):
                    h.update(chunk)
    except OSError as exc:
        raise DatasetError(f"{path}: cannot be read ({exc.strerror or exc})") from exc
    return h.hexdigest()
