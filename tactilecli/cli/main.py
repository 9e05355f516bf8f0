"""The ``tactilecli`` application: one Typer app, command modules registered into it.

One way to register a command: a command module (:data:`COMMAND_MODULES`) defines each command
as a module-level function wrapped in ``@cli_command`` (no ``@app.command`` at import), imports
what the command needs inside its body (``--help`` loads no heavy library), and exposes
``register(app, groups)``, which only binds those functions to their names
(``app.command("probe")(probe_cmd)``) and creates the module's own sub-apps. ``groups`` holds
the shared sub-apps (``world``) so that several modules can add commands to one group.

Exit codes, the same for every command: 0 success; 1 any error, usage errors included (an
unknown option, a bad option value, a missing argument, no command: one line ``error: ...``
naming the option and the valid values, never Typer's box); 130 Ctrl-C.
"""

from __future__ import annotations

import importlib
import sys
from collections.abc import Sequence
from typing import Annotated, Any

import typer
from typer.core import TyperGroup, TyperOption

from tactilecli import __version__
from tactilecli.cli._common import STATE, console

try:  # typer >= 0.20 carries its own copy of click
    from typer._click import exceptions as _click_exc
except ImportError:  # pragma: no cover - older typer on click
    from click import exceptions as _click_exc  # type: ignore[no-redef]  # the same module, older typer

#: Exit code of a usage error (documented in docs/architecture.md and the user guide).
USAGE_EXIT = 1


def _choices(param: Any) -> list[str] | None:
    desc = getattr(param, "type_descriptor", None)
    raw = getattr(desc, "choices", None) if desc is not None and getattr(desc, "is_choice", False) else None
    if raw is None:
        raw = getattr(getattr(param, "type", None), "choices", None)
    if not raw:
        return None
    return [str(getattr(c, "value", c)) for c in raw]


def _given(param: Any, args: Sequence[str]) -> str | None:
    """The value the user gave for an option, read back from the command line."""
    opts = [o for o in (*getattr(param, "opts", ()), *getattr(param, "secondary_opts", ())) if o.startswith("-")]
    for i, tok in enumerate(args):
        for o in opts:
            if tok == o and i + 1 < len(args):
                return args[i + 1]
            if o.startswith("--") and tok.startswith(o + "="):
                return tok[len(o) + 1:]
    return None


def _names(param: Any) -> str:
    opts = [o for o in getattr(param, "opts", ()) if o.startswith("-")]
    if opts:
        return sorted(opts, key=lambda o: not o.startswith("--"))[0]
    return str(getattr(param, "metavar", None) or getattr(param, "name", "") or "").upper()


def _clean(message: str) -> str:
    message = message.strip().rstrip(".")
    for prefix in ("Value error, ", "Invalid value: "):
        if message.startswith(prefix):
            message = message[len(prefix):]
    return message[:1].lower() + message[1:]


def usage_line(exc: _click_exc.ClickException, args: Sequence[str]) -> str:
    """One line for a usage error: what was wrong, where, and what was expected."""
    ctx = getattr(exc, "ctx", None)
    where = f" (see `{ctx.command_path} --help`)" if ctx is not None else ""
    param = getattr(exc, "param", None)
    if isinstance(exc, _click_exc.MissingParameter) and param is not None:
        kind = "option" if getattr(param, "param_type_name", "") == "option" else "argument"
        choices = _choices(param)
        expected = f": one of {', '.join(choices)}" if choices else ""
        help_text = (getattr(param, "help", None) or "").strip().rstrip(".")
        return f"missing {kind} {_names(param)}{expected}" + (f": {help_text}" if help_text and not choices else "") + where
    if isinstance(exc, _click_exc.BadParameter) and param is not None:
        value = _given(param, args)
        head = _names(param) + (f" {value!r}" if value is not None else "")
        choices = _choices(param)
        if choices:
            return f"{head}: expected one of {', '.join(choices)}{where}"
        lo, hi = getattr(param, "min", None), getattr(param, "max", None)
        if lo is not None or hi is not None:
            kind = "an integer" if getattr(getattr(param, "type_descriptor", None), "annotation", None) is int else "a number"
            bounds = " and ".join(b for b in (f">= {lo}" if lo is not None else "", f"<= {hi}" if hi is not None else "") if b)
            return f"{head}: expected {kind} {bounds}{where}"
        return f"{head}: {_clean(exc.message)}{where}"
    if isinstance(exc, _click_exc.NoSuchOption):
        near = sorted(exc.possibilities or [])
        return f"no option {exc.option_name}" + (f"; did you mean {' or '.join(near)}?" if near else "") + where
    if isinstance(exc, _click_exc.BadOptionUsage):
        return f"{_clean(exc.message)}{where}"
    message = _clean(exc.format_message())
    if message.startswith("no such command") and ctx is not None and hasattr(ctx.command, "list_commands"):
        return f"{message}; expected one of {', '.join(ctx.command.list_commands(ctx))}{where}"
    if message.startswith("got unexpected extra argument") and ctx is not None:
        flags = [tok for tok in args if any(tok in getattr(p, "opts", ()) and getattr(p, "is_flag", False)
                                            for p in ctx.command.params)]
        if flags:
            return f"{message}: {', '.join(dict.fromkeys(flags))} is a flag and takes no value{where}"
    return f"{message}{where}"


class _App(TyperGroup):
    """The root group: usage errors become the toolkit's one line and exit code 1."""

    def main(self, args: Sequence[str] | None = None, prog_name: str | None = None,  # type: ignore[override]  # Click: overloads
             complete_var: str | None = None, standalone_mode: bool = True, **extra: Any) -> Any:
        argv = list(sys.argv[1:] if args is None else args)
        _plain_help(self)
        try:
            code = super().main(argv, prog_name, complete_var, standalone_mode=False, **extra)
        except _click_exc.NoArgsIsHelpError as exc:
            text = exc.ctx.get_help()  # (a rich help would print itself and return "")
            if text:
                print(text)
            code = USAGE_EXIT
        except _click_exc.ClickException as exc:
            console.print(f"[bold red]error:[/] {_escape(usage_line(exc, argv))}", markup=True, soft_wrap=True)
            code = USAGE_EXIT if isinstance(exc, _click_exc.UsageError) else 1
        except typer.Abort:
            console.print("[yellow]interrupted[/]")
            code = 130
        code = code if isinstance(code, int) else 0
        if standalone_mode:
            sys.exit(code)
        return code


def _plain_help(command: Any) -> None:
    """Help as plain text, for every command and group.

    Plain help fits 80 columns, can be grepped, and starts fast: Typer's boxed help loads
    ``typer.rich_utils`` and ``rich.markdown`` (markdown-it), about 0.3 s of a ``--help`` on a
    2-core box (docs/benchmarks.md, start-up).
    """
    if hasattr(command, "rich_markup_mode"):
        command.rich_markup_mode = None
    for sub in (getattr(command, "commands", None) or {}).values():
        _plain_help(sub)


def _escape(text: str) -> str:
    from rich.markup import escape

    return escape(text)


def _flags_show_as_flags() -> None:
    """Typer >= 0.20 prints a ``<bool>`` type after every flag (``--json <bool>``), which reads as if
    ``--json true`` were accepted; a flag takes no value, so its help shows no type."""
    original = getattr(TyperOption, "display_type_rich", None)
    if original is None or getattr(original, "_tactilecli", False):
        return

    def display_type_rich(self: Any, ctx: Any) -> str | None:
        if getattr(self, "is_flag", False) and not getattr(self, "count", False):
            return None
        return original(self, ctx)

    display_type_rich._tactilecli = True  # type: ignore[attr-defined]  # marks the patch
    TyperOption.display_type_rich = display_type_rich  # type: ignore[method-assign]  # the patch


def _flags_need_no_pydantic() -> None:
    """Typer >= 0.20 coerces every parameter through a pydantic adapter built on first use, and
    builds it even for a flag's ``None`` (the ``--help`` of a group): importing pydantic costs a
    third of a second before any help is shown. A flag is a bool or nothing: no adapter needed."""
    try:
        from typer import _coercion
        from typer.core import _TyperParameter
    except ImportError:  # pragma: no cover - older typer: no adapters
        return
    original = getattr(_TyperParameter, "get_runtime_param", None)
    passthrough = getattr(_coercion, "PassThroughRuntimeParam", None)
    if original is None or passthrough is None or getattr(original, "_tactilecli", False):
        return

    def get_runtime_param(self: Any) -> Any:
        desc = getattr(self, "type_descriptor", None)
        if (getattr(self, "_runtime_param", 1) is None and getattr(self, "is_flag", False)
                and desc is not None and getattr(desc, "annotation", None) is bool):
            self._runtime_param = passthrough(annotation=bool, parameter_info=desc.parameter_info)
        return original(self)

    get_runtime_param._tactilecli = True  # type: ignore[attr-defined]  # marks the patch
    _TyperParameter.get_runtime_param = get_runtime_param  # type: ignore[method-assign]  # the patch


_flags_show_as_flags()
_flags_need_no_pydantic()

#: Command modules under ``tactilecli.cli``, in help order.
COMMAND_MODULES: tuple[str, ...] = (
    "inspect",    # inspect
    "ingest",     # ingest
    "world",      # capture, world catalogue|benchmark|listen
    "rep",        # train-rep, evaluate, decode, embed, experiment
    "probe",      # probe
    "report",     # report, demo
    "scenes",     # world demos, ingest-demos
    "policy",     # train-policy, evaluate-policy, policy-experiment, diagnose-policy
    "hardware",   # devices
    "export",     # export lerobot, import lerobot (pyarrow/PyAV imported inside the commands)
)

app = typer.Typer(
    cls=_App,
    name="tactilecli",
    help="Robot tactile interactive perception: recordings, features, object embeddings, policies.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)
world_app = typer.Typer(help="The synthetic exploration world and its task scenes.", no_args_is_help=True)
app.add_typer(world_app, name="world")
GROUPS: dict[str, typer.Typer] = {"world": world_app}


def _version(value: bool) -> None:
    if value:
        typer.echo(f"tactilecli {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    debug: Annotated[bool, typer.Option("--debug", help="Show tracebacks for errors.")] = False,
    version: Annotated[
        bool, typer.Option("--version", callback=_version, is_eager=True, help="Print the version.")
    ] = False,
) -> None:
    STATE.debug = debug


def _register_all() -> None:
    for name in COMMAND_MODULES:
        importlib.import_module(f"tactilecli.cli.{name}").register(app, GROUPS)


_register_all()


def main() -> None:
    app()


if __name__ == "__main__":
    main()
