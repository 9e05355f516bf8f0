"""The progress callback every long-running library function takes.

``on_progress(done, total, status)``: ``done`` counts finished units (a float where a unit
reports progress inside itself, as a rollout episode does), ``total`` is the number of units
(``None`` when unknown) and ``status`` is a short text shown beside the bar. A function reports
``(0, total, ...)`` once its inputs are checked, so a caller can open its bar then, knowing the
total. The library never draws anything itself: the CLI's Rich adapter is
:class:`tactilecli.cli._common.LazyBar`.
"""

from __future__ import annotations

from collections.abc import Callable

__all__ = ["ProgressFn"]

#: ``on_progress(done, total, status)``; an ``int`` count is a ``float`` to the type checker.
ProgressFn = Callable[[float, "int | None", str], None]
