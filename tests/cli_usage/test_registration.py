"""One way to register a command (docs/architecture.md, "CLI conventions"): every command is a
module-level function of a module in ``cli.main.COMMAND_MODULES``, wrapped in ``cli_command`` and
bound to its name by that module's ``register``."""

from __future__ import annotations

import importlib

from typer.main import get_command

from tactilecli.cli.main import COMMAND_MODULES, app


def _callbacks() -> list[tuple[str, object]]:
    root = get_command(app)
    out = []
    for name, cmd in root.commands.items():  # type: ignore[attr-defined]
        subs = getattr(cmd, "commands", None)
        for sub, c in (subs.items() if subs else [(None, cmd)]):
            out.append((" ".join(n for n in (name, sub) if n), c.callback))
    return out


def test_every_command_is_a_module_level_function_wrapped_in_cli_command() -> None:
    modules = {f"tactilecli.cli.{m}" for m in COMMAND_MODULES}
    found = _callbacks()
    assert len(found) >= 20
    for name, callback in found:
        ours = getattr(callback, "__wrapped__", callback)  # Typer's converter wraps the function it was given
        raw = getattr(ours, "__wrapped__", None)
        assert raw is not None and ours.__code__.co_name == "wrapper", f"{name}: not wrapped in cli_command"
        assert raw.__module__ in modules, (name, raw.__module__)
        assert "<locals>" not in raw.__qualname__, f"{name}: defined inside a function ({raw.__qualname__})"
        assert getattr(importlib.import_module(raw.__module__), raw.__name__) is ours, name
