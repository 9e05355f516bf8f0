"""Fresh exploration recordings of scene objects (for the policy's object context at rollout).

The exploration is captured by the toolkit's simulated driver (``tactilecli.drivers.trials``)
on the scene object's own world ``ObjectSpec``, so the recording, the hidden properties and the
scene behaviour agree. ``world`` must not import ``drivers`` at module level (rooms rule), so
the capture function is looked up when called; pass ``capture=`` to use another one.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from pathlib import Path
from typing import Any

from tactilecli.errors import ConfigError
from tactilecli.scenes._spec import SceneObjectSpec

__all__ = ["explore_object"]


def explore_object(spec: SceneObjectSpec, *, out: Path, eps: list[str] | None = None, seed: int = 0,
                   capture: Callable[..., Path] | None = None) -> Path:
    """Capture one exploration trial of ``spec`` into ``out`` (an ``.mcap`` path the caller owns:
    a rollout explores every object it meets, 38 MB each) and return the recording's path."""
    if spec.source is None:
        raise ConfigError(f"object {spec.object_id}: no world ObjectSpec to explore")
    if capture is None:
        try:
            capture = importlib.import_module("tactilecli.drivers.trials").capture_trial
        except (ImportError, AttributeError) as exc:
            raise ConfigError(f"exploration needs tactilecli.drivers.trials.capture_trial ({exc})") from exc
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    kwargs: dict[str, Any] = {"seed": seed, "trial_id": f"{spec.object_id.replace(':', '-')}-explore-s{seed}"}
    if eps is not None:
        kwargs["eps"] = list(eps)
    return Path(capture(spec.source, out, **kwargs))
