"""``--seeds`` lists: one parser for every command that runs several seeds."""

from __future__ import annotations

from tactilecli.errors import ConfigError

__all__ = ["parse_seeds"]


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
