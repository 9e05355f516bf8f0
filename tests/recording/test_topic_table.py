"""The toolkit's topic strings live in one table, ``tactilecli.recording.topics.TOPICS``."""

from __future__ import annotations

import ast
from pathlib import Path

from tactilecli.recording.topics import TOPICS

PACKAGE = Path(__file__).resolve().parents[2] / "tactilecli"


def test_no_module_spells_a_topic_of_the_table() -> None:
    topics = {topic for topic, _type in TOPICS.values()}
    found = []
    for path in sorted(PACKAGE.rglob("*.py")):
        if path == PACKAGE / "recording" / "topics.py":
            continue
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Constant) and node.value in topics:
                found.append(f"{path.relative_to(PACKAGE.parent)}:{node.lineno}: {node.value}")
    assert found == [], "use recording.topics.TOPICS instead of:\n" + "\n".join(found)
