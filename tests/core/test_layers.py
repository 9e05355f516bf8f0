"""The rule between the rooms (docs/architecture.md, "Rooms and the rule between them"): a lower
room never imports a higher one. Every module under tactilecli/ is parsed with ``ast``; every
import counts, wherever it is (module level, inside a function, under ``TYPE_CHECKING``, relative),
and so does a string naming a tactilecli module (``importlib.import_module``, lazy re-export maps,
the pipeline's stage table), since those are imports made later."""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PACKAGE = ROOT / "tactilecli"

#: Rooms low to high; rooms in one tuple are siblings (they may import each other).
ROOMS: list[tuple[str, ...]] = [
    # the ground floor: "__init__" is tactilecli/__init__.py; config.py is the one configuration API
    ("__init__", "errors", "labels", "seeds", "parallel", "jsonio", "progress", "_lazy", "schemas", "config"),
    ("recording",),
    ("features",),
    ("dataset",),
    ("export",),  # imports only dataset and below (LeRobot datasets out and in)
    ("world",),
    ("drivers",),
    ("scenes",),
    ("text",),
    ("models",),
    ("train", "evaluate"),
    ("policy",),
    ("report",),
    ("pipeline",),  # tactilecli/pipeline.py: the demo chain, just below cli
    ("cli",),
]
RANK = {room: i for i, group in enumerate(ROOMS) for room in group}

#: (importing module, imported module) -> why it is allowed. None today; a new one needs a reason
#: here and a line in docs/architecture.md.
EXCEPTIONS: dict[tuple[str, str], str] = {}

_MODULE_NAME = re.compile(r"tactilecli(\.[A-Za-z_][A-Za-z0-9_]*)*")


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def is_module(name: str) -> bool:
    rel = Path(*name.split("."))
    return (ROOT / rel).with_suffix(".py").is_file() or (ROOT / rel / "__init__.py").is_file()


def room(module: str) -> str:
    parts = module.split(".")
    return "__init__" if len(parts) == 1 else parts[1]


def imports(source: str, module: str, *, is_package: bool) -> list[tuple[int, str]]:
    """(line, imported tactilecli module) for every import of ``source``, ``module``'s text."""
    package = module if is_package else module.rpartition(".")[0]
    found: list[tuple[int, str]] = []
    for node in ast.walk(ast.parse(source)):
        names: list[str] = []
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - (node.level - 1)]
                names = [".".join(base + ([node.module] if node.module else []))]
            else:
                names = [node.module or ""]
        elif isinstance(node, ast.Constant) and isinstance(node.value, str) and _MODULE_NAME.fullmatch(node.value):
            names = [node.value] if is_module(node.value) else []  # "tactilecli.trial" is a metadata record
        found += [(node.lineno, n) for n in names if n == "tactilecli" or n.startswith("tactilecli.")]
    return found


def modules() -> list[Path]:
    return sorted(PACKAGE.rglob("*.py"))


def test_every_room_is_placed() -> None:
    rooms = {room(module_name(p)) for p in modules()}
    unplaced = sorted(rooms - set(RANK))
    assert not unplaced, f"rooms {unplaced} have no place in ROOMS: add them here and in docs/architecture.md"


def test_no_lower_room_imports_a_higher_one() -> None:
    violations, used = [], set()
    for path in modules():
        module = module_name(path)
        for line, target in imports(path.read_text(encoding="utf-8"), module, is_package=path.name == "__init__.py"):
            src, dst = room(module), room(target)
            if dst not in RANK or RANK[dst] <= RANK[src]:
                continue
            if (module, target) in EXCEPTIONS:
                used.add((module, target))
                continue
            violations.append(f"{path.relative_to(ROOT)}:{line}: {src} imports {target} ({dst} is above {src})")
    assert not violations, "\n".join(violations)
    assert used == set(EXCEPTIONS), f"exceptions no longer needed: {sorted(set(EXCEPTIONS) - used)}"


def test_nothing_outside_the_cli_imports_it() -> None:
    """The CLI is the top: no library module reaches into it (its docstrings may name it)."""
    hits = [f"{p.relative_to(ROOT)}:{line}: {target}" for p in modules() if room(module_name(p)) != "cli"
            for line, target in imports(p.read_text(encoding="utf-8"), module_name(p), is_package=p.name == "__init__.py")
            if room(target) == "cli"]
    assert not hits, "\n".join(hits)


def test_the_report_never_imports_a_model() -> None:
    """The report reads what the stages wrote (JSON, Parquet, the run's stored anchors) and never
    recomputes a model, so it imports none of the rooms that hold or run one."""
    model_rooms = {"text", "models", "train", "evaluate", "policy"}
    hits = [f"{p.relative_to(ROOT)}:{line}: {target}" for p in sorted((PACKAGE / "report").rglob("*.py"))
            for line, target in imports(p.read_text(encoding="utf-8"), module_name(p), is_package=p.name == "__init__.py")
            if room(target) in model_rooms]
    assert not hits, "\n".join(hits)


def test_the_scan_sees_every_kind_of_import() -> None:
    source = '''
"""Docstring naming tactilecli.cli._common.LazyBar is not an import."""
from typing import TYPE_CHECKING
import tactilecli.recording
from . import sibling
from ..models import model
if TYPE_CHECKING:
    from tactilecli.policy import act
def later():
    from tactilecli.report.builder import build_report
    import importlib
    return importlib.import_module("tactilecli.scenes.benchmark"), "tactilecli.trial"
'''
    found = sorted(name for _, name in imports(source, "tactilecli.train.loop", is_package=False))
    assert found == ["tactilecli.models", "tactilecli.policy", "tactilecli.recording", "tactilecli.report.builder",
                     "tactilecli.scenes.benchmark", "tactilecli.train"]
    assert [n for _, n in imports("from .. import x", "tactilecli.dataset.store", is_package=False)] == ["tactilecli"]
    assert [n for _, n in imports("from . import y", "tactilecli.policy.act", is_package=True)] == ["tactilecli.policy.act"]


def _documented_order() -> list[list[str]]:
    text = (ROOT / "docs" / "architecture.md").read_text(encoding="utf-8")
    start = text.index("A lower room never imports a higher one. Order, low to high:")
    para = text[start:].split("\n\n", 2)[1]
    para = para[: para.index("`export`")] if "`export`" in para else para
    groups = []
    for part in re.split(r"\s<\s", para):
        lead = re.match(r"\s*((?:`[^`]+`\s*,?\s*)+)", part)  # `a, b` or `a`, `b`; a description may follow
        assert lead, f"docs/architecture.md: no room named in {part!r}"
        groups.append([name.strip() for name in re.split(r"[`,]", lead.group(1)) if name.strip()])
    return groups


def test_the_order_is_the_documented_one() -> None:
    doc = _documented_order()
    named = [name for group in doc for name in group]
    assert set(named) <= set(RANK), f"docs/architecture.md names rooms this test does not know: {set(named) - set(RANK)}"
    ranks = [sorted({RANK[n] for n in group}) for group in doc]
    assert all(len(r) == 1 for r in ranks), f"a documented group spans rooms: {doc}"
    flat = [r[0] for r in ranks]
    assert flat == sorted(flat) and len(set(flat)) == len(flat), f"documented order {doc} differs from ROOMS"
    for must in ("recording", "dataset", "world", "drivers", "scenes", "models", "policy", "report", "pipeline", "cli"):
        assert must in named, f"docs/architecture.md's order leaves out {must}"


@pytest.mark.parametrize("name", ["tactilecli.cli", "tactilecli.pipeline", "tactilecli.schemas", "tactilecli.scenes.benchmark"])
def test_module_names_resolve(name: str) -> None:
    assert is_module(name)
