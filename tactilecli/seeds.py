"""``--seeds`` lists: one parser for every command that runs several seeds, one check for every
library function that takes them.

The CLI parses the text (:func:`parse_seeds`); the library functions (``run_experiment``,
``run_suites``, ``run_policy_experiment``) take a sequence of ints and check it
(:func:`check_seeds`).
"""

from __future__ import annotations

from collections.abc import Iterable

from tactilecli.errors import ConfigError

__all__ = ["SEEDS_HELP", "check_seeds", "parse_seeds"]

#: The ``--seeds`` help of every command that takes it.
SEEDS_HELP = "Seeds: ranges and lists, e.g. 0-7, 0,2,5 or 0-2,7."


def parse_seeds(text: str) -> list[int]:
    """``"0-7"`` -> [0..7]; ``"0,3,5"`` -> [0, 3, 5]; ranges and lists combine (``"0-2,7"``);
    sorted, without repeats. Raises ConfigError naming the value otherwise."""
    seeds: set[int] = set()
    try:
        for part in text.split(","):
            part = part.strip()
            if "-" in part:
                lo, hi = (int(p) for p in part.split("-", 1))
                if hi < lo:
                    raise ValueError
                seeds.update(range(lo, hi + 1))
            elif part:
                seeds.add(int(part))
    except ValueError:
        raise ConfigError(f"--seeds {text!r}: expected a list like 0-7 or 0,2,5 (non-negative, ranges ascending)") from None
    if not seeds or min(seeds) < 0:
        raise ConfigError(f"--seeds {text!r}: expected at least one non-negative seed")
    return sorted(seeds)


def check_seeds(seeds: Iterable[int]) -> list[int]:
    """``seeds`` sorted, without repeats: a non-empty sequence of non-negative ints (text goes
    through :func:`parse_seeds` first). Raises ConfigError naming the value otherwise."""
    if isinstance(seeds, (str, bytes)):
        raise ConfigError(f"seeds {seeds!r}: expected a sequence of ints (parse text such as 0-7 with "
                          "tactilecli.seeds.parse_seeds)")
    try:
        items = list(seeds)
    except TypeError:
        raise ConfigError(f"seeds {seeds!r}: expected a sequence of ints") from None
    bad = [s for s in items if isinstance(s, bool) or not isinstance(s, int) or s < 0]
    if bad or not items:
        raise ConfigError(f"seeds {items!r}: expected at least one seed, each a non-negative int")
    return sorted(set(items))
