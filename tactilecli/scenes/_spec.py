"""The scene's view of a synthetic-world object: geometry, hidden properties, appearance.

Every object in a task scene is an object of the synthetic exploration world
(``tactilecli.world.catalogue``); :func:`scene_spec` reads the fields a scene needs from the
world's ``ObjectSpec`` so that the object's exploration recording, its hidden properties and its
behaviour in the scene agree. Objects that differ only in hidden properties (content, fill,
content mass, rigidity of an identical-looking shell) share ``visual_key`` and therefore render
identically.

Units: metres, kilograms.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from typing import Any

from tactilecli.errors import ConfigError

__all__ = ["FRICTION", "SceneObjectSpec", "scene_spec"]

#: Coulomb friction of the gripper pads against each shell material (dimensionless).
FRICTION: dict[str, float] = {"plastic": 0.6, "metal": 0.45, "glass": 0.4, "cardboard": 0.7}


@dataclass(frozen=True)
class SceneObjectSpec:
    """What a scene needs of one object.

    radius_m, height_m: the cylinder the shell is modelled as (boxes: half-width, height).
    empty_mass_kg: the shell; content_mass_kg: what is inside (0 when empty).
    visual_key: objects with the same key look the same to the cameras.
    source: the world ObjectSpec this was read from (kept for the exploration capture).
    """

    object_id: str
    radius_m: float
    height_m: float
    empty_mass_kg: float
    material: str
    rigidity: str
    content: str
    fill: str
    content_mass_kg: float
    visual_key: str
    shape: str = "cylinder"
    source: Any = None

    @property
    def mass_kg(self) -> float:
        return self.empty_mass_kg + self.content_mass_kg

    @property
    def filled(self) -> bool:
        return self.content != "empty"

    def rgba(self) -> tuple[float, float, float, float]:
        """A colour derived only from ``visual_key`` (never from hidden properties)."""
        digest = hashlib.sha256(self.visual_key.encode()).digest()
        r, g, b = (0.25 + 0.6 * digest[i] / 255.0 for i in range(3))
        return (round(r, 3), round(g, 3), round(b, 3), 1.0)

    def facts(self) -> dict[str, str]:
        """Object facts as the ``tactilecli.object`` metadata record holds them (strings)."""
        return {
            "object_id": self.object_id,
            "content": self.content,
            "fill": self.fill,
            "material": self.material,
            "rigidity": self.rigidity,
            "radius_m": f"{self.radius_m:.4f}",
            "height_m": f"{self.height_m:.4f}",
            "empty_mass_kg": f"{self.empty_mass_kg:.4f}",
            "content_mass_kg": f"{self.content_mass_kg:.4f}",
            "visual_key": self.visual_key,
        }


def _pick(obj: Any, names: tuple[str, ...], what: str) -> Any:
    for name in names:
        if isinstance(obj, dict) and name in obj:
            return obj[name]
        if hasattr(obj, name):
            return getattr(obj, name)
    for nested in ("geometry", "shell", "contents", "properties"):
        inner = obj.get(nested) if isinstance(obj, dict) else getattr(obj, nested, None)
        if inner is not None:
            for name in names:
                if isinstance(inner, dict) and name in inner:
                    return inner[name]
                if hasattr(inner, name):
                    return getattr(inner, name)
    ident = getattr(obj, "object_id", None) or (obj.get("object_id") if isinstance(obj, dict) else repr(obj))
    raise ConfigError(f"object {ident}: no {what} field (looked for {', '.join(names)})")


def _value(x: Any) -> Any:
    return getattr(x, "value", x)


def scene_spec(obj: Any) -> SceneObjectSpec:
    """Read a world ``ObjectSpec`` (or a dict with the same fields) into a :class:`SceneObjectSpec`."""
    if isinstance(obj, SceneObjectSpec):
        return obj
    object_id = str(_pick(obj, ("object_id", "id", "name"), "object id"))
    radius = float(_pick(obj, ("radius_m", "radius"), "radius"))
    height = float(_pick(obj, ("height_m", "height"), "height"))
    empty_mass = float(_pick(obj, ("empty_mass_kg", "shell_mass_kg", "mass_empty_kg", "mass_kg"), "empty mass"))
    material = str(_value(_pick(obj, ("material",), "material")))
    rigidity = str(_value(_pick(obj, ("rigidity",), "rigidity")))
    content = str(_value(_pick(obj, ("content",), "content")))
    fill = str(_value(_pick(obj, ("fill",), "fill")))
    try:
        content_mass = float(_pick(obj, ("content_mass_kg", "contents_mass_kg"), "content mass"))
    except ConfigError:
        content_mass = 0.0
    try:
        visual = str(_pick(obj, ("visual_key", "appearance", "model", "instance", "family"), "appearance"))
    except ConfigError:
        visual = object_id.split(":")[0]
    if radius <= 0 or height <= 0:
        raise ConfigError(f"object {object_id}: radius {radius} m / height {height} m, expected both > 0")
    return SceneObjectSpec(
        object_id=object_id,
        radius_m=radius,
        height_m=height,
        empty_mass_kg=empty_mass,
        material=material,
        rigidity=rigidity,
        content=content,
        fill=fill,
        content_mass_kg=content_mass if content != "empty" else 0.0,
        visual_key=visual,
        source=obj,
    )
