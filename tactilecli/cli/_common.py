"""What every command shares: one error boundary, JSON output, Rich consoles, progress bars.

Conventions (see docs/architecture.md):

- Human text goes to stderr (``console``); with ``--json`` a command prints exactly one JSON
  document on stdout (``emit_json``) and nothing else there.
- A :class:`~tactilecli.errors.TactileError` becomes one red line ``error: <message>`` on
  stderr and exit code 1. With the global ``--debug`` flag the traceback is shown too.
- A usage error (unknown option, bad option value, missing argument) is the same one line,
  listing the valid values where there is a fixed set, and exit code 1 too (see
  ``tactilecli.cli.main``): every error exits 1, Ctrl-C 130, success 0.
- Ctrl-C exits with code 130 after the library has finalised what it was writing: the first
  SIGINT raises ``KeyboardInterrupt`` and switches SIGINT off for the rest of the process, so a
  second Ctrl-C during clean-up (workers terminated, staging removed; see
  :mod:`tactilecli.parallel`) is ignored instead of giving a traceback.
- SIGTERM is handled the same way and exits 143: the first raises
  :class:`~tactilecli.errors.Terminated` (a ``KeyboardInterrupt``), later ones are ignored. Only
  SIGKILL ends a command without its clean-up.
"""

from __future__ import annotations

import errno
import functools
import json
import signal
import sys
import threading
from collections.abc import Callable, Iterable, Iterator
from contextlib import ExitStack, contextmanager
from enum import Enum
from typing import Any, TypeVar

import typer
from rich.console import Console
from rich.markup import escape

from tactilecli.errors import TactileError, Terminated
from tactilecli.jsonio import to_jsonable

__all__ = ["STATE", "LazyBar", "choice_enum", "cli_command", "console", "emit_json", "lazy_progress",
           "progress_bar"]

#: Human-facing output: always stderr, so stdout stays clean for ``--json``.
console = Console(stderr=True, highlight=False, emoji=False)


class _State:
    debug: bool = False


STATE = _State()

F = TypeVar("F", bound=Callable[..., Any])

#: OS errors that say something about the machine, not about the toolkit: one line with a hint
#: (any other OSError is a bug and keeps its traceback)
ENVIRONMENT_ERRNOS: dict[int, str] = {
    errno.ENOSPC: "free some space",
    errno.EDQUOT: "free some space or raise the disk quota",
    errno.EFBIG: "the file size limit (ulimit -f) is too small",
    errno.EACCES: "check the folder's permissions",
    errno.EPERM: "check the folder's permissions",
    errno.EROFS: "the file system is read-only; choose another folder",
}


def environment_error_line(exc: OSError) -> str | None:
    """The one line for an OS error about the machine (disk full, no permission), else None."""
    hint = ENVIRONMENT_ERRNOS.get(exc.errno or -1)
    if hint is None:
        return None
    what = (exc.strerror or str(exc)).lower()
    where = f": {exc.filename}" if exc.filename else ""
    return f"{what}{where}; {hint}, then run the command again (finished parts are kept)"


def _interrupt_once(signum: int, frame: Any) -> None:
    """The first SIGINT: ignore every later one, then interrupt the command."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    raise KeyboardInterrupt


def _terminate_once(signum: int, frame: Any) -> None:
    """The first SIGTERM: ignore every later SIGTERM and SIGINT, then stop the command."""
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    raise Terminated


def cli_command(fn: F) -> F:
    """Wrap a Typer command so that toolkit errors become one clear line and exit code 1.

    Ctrl-C becomes one ``interrupted`` line and exit code 130; SIGINT stays ignored after the first.
    """

    @functools.wraps(fn)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        in_main = threading.current_thread() is threading.main_thread()
        previous = signal.signal(signal.SIGINT, _interrupt_once) if in_main else None
        previous_term = signal.signal(signal.SIGTERM, _terminate_once) if in_main else None
        try:
            return fn(*args, **kwargs)
        except TactileError as exc:
            if STATE.debug:
                console.print_exception()
            console.print(f"[bold red]error:[/] {escape(str(exc))}", markup=True, soft_wrap=True)
            raise typer.Exit(1) from None
        except OSError as exc:
            line = environment_error_line(exc)
            if line is None:
                raise
            if STATE.debug:
                console.print_exception()
            console.print(f"[bold red]error:[/] {escape(line)}", markup=True, soft_wrap=True)
            raise typer.Exit(1) from None
        except Terminated:
            previous = previous_term = signal.SIG_IGN if in_main else None  # off until the process exits
            console.print("[yellow]terminated[/]")
            raise typer.Exit(143) from None
        except KeyboardInterrupt:
            previous = signal.SIG_IGN if in_main else None  # stays off until the process exits
            console.print("[yellow]interrupted[/]")
            raise typer.Exit(130) from None
        finally:
            if previous is not None:
                signal.signal(signal.SIGINT, previous)
            if previous_term is not None:
                signal.signal(signal.SIGTERM, previous_term)

    return wrapper  # type: ignore[return-value]  # functools.wraps: the command's own signature


def choice_enum(name: str, values: Iterable[str]) -> type[Enum]:
    """A registry's names (``PRESETS``) as a ``str`` Enum for an option: ``--help`` shows
    ``<a|b|c>`` and a wrong value is the usage error line ``--preset 'x': expected one of a, b, c``.
    A ``-`` in a name is ``_`` in the member's name (``Preset.lerobot_size.value == "lerobot-size"``)."""
    return Enum(name, {v.replace("-", "_"): v for v in values}, type=str)  # type: ignore[return-value]  # the functional API makes a str Enum


def emit_json(doc: Any) -> None:
    """Print one JSON document on stdout."""
    sys.stdout.write(json.dumps(to_jsonable(doc), indent=2, sort_keys=False) + "\n")
    sys.stdout.flush()


@contextmanager
def progress_bar(description: str, total: float | None, *, disable: bool = False) -> Iterator[Callable[..., None]]:
    """A Rich progress bar on stderr; yields ``advance(n=1, **fields)``.

    ``fields`` may carry ``status=...`` text shown after the bar (loss, accuracy).
    """
    from rich.progress import (  # here, not at the top: --help does not load it
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    progress = Progress(
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        TimeRemainingColumn(),
        TextColumn("{task.fields[status]}"),
        console=console,
        transient=False,
        disable=disable,
    )
    with progress:
        task = progress.add_task(description, total=total, status="")

        def advance(n: float = 1, **fields: Any) -> None:
            status = fields.pop("status", None)
            if status is not None:
                progress.update(task, advance=n, status=str(status))
            else:
                progress.update(task, advance=n)

        yield advance


class LazyBar:
    """A library's ``on_progress(done, total, status)`` (:data:`tactilecli.progress.ProgressFn`)
    drawn as a Rich bar on stderr, opened at its first report and closed with ``stack``.

    Libraries report ``(0, total, ...)`` once their inputs are checked, so a bad input is one error
    line with no bar above it, and the bar knows its total. ``disable`` (a command's ``--json``)
    draws nothing; stdout is never written either way.
    """

    def __init__(self, stack: ExitStack, description: str, *, disable: bool = False) -> None:
        self.stack = stack
        self.description = description
        self.disable = disable
        self.advance: Callable[..., None] | None = None
        self.done = 0.0

    def __call__(self, done: float, total: int | None, status: str) -> None:
        if self.advance is None:
            self.advance = self.stack.enter_context(progress_bar(self.description, total, disable=self.disable))
        self.advance(max(0.0, done - self.done), status=status)
        self.done = max(self.done, done)


@contextmanager
def lazy_progress(description: str, disable: bool = False) -> Iterator[LazyBar]:
    """A :class:`LazyBar` for the ``with`` block: the bar (if one opened) closes at its end."""
    with ExitStack() as stack:
        yield LazyBar(stack, description, disable=disable)
