"""Closed vocabularies shared by every stage: property axes, their classes, and the EPs."""

from __future__ import annotations

from enum import Enum

__all__ = ["AXES", "AXIS_CLASSES", "EP", "EP_ORDER", "TRANSIT"]


class EP(str, Enum):
    """The six exploratory procedures of the paper, in the order they are run."""

    swing = "swing"
    shake = "shake"
    tap_table = "tap_table"
    tap_cavity = "tap_cavity"
    squeeze = "squeeze"
    slide = "slide"


EP_ORDER: tuple[EP, ...] = (EP.swing, EP.shake, EP.tap_table, EP.tap_cavity, EP.squeeze, EP.slide)

#: Label of a window (or a recording span) that falls in no EP: grasp, lift, carry, pauses.
TRANSIT = "transit"

#: Property axes in the paper's order.
AXES: tuple[str, ...] = ("content", "fill", "material", "rigidity")

#: Classes per axis, in a fixed order used for confusion matrices and one-hot heads.
AXIS_CLASSES: dict[str, tuple[str, ...]] = {
    "content": ("empty", "solid", "granular", "liquid"),
    "fill": ("empty", "half", "full"),
    "material": ("plastic", "metal", "glass"),
    "rigidity": ("rigid", "deformable"),
}
