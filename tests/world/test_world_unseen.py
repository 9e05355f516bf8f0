"""Unseen objects come from shifted priors, and the new shapes follow their own physics."""

from __future__ import annotations

import math

import pytest

from tactilecli.world import physics
from tactilecli.world.catalogue import EVAL_SPOTS, TRAIN_SPOTS, UNSEEN_SPOTS, containers, plan_trials
from tactilecli.world.materials import CONTENT_SUBSTANCES
from tactilecli.world.objects import inner_volume, make_container, make_object, parse_spec


def test_unseen_priors_are_shifted() -> None:
    plans = plan_trials("paper")
    train = [p for p in plans if p.split == "train"]
    unseen = [p for p in plans if p.split == "unseen"]
    train_walls = {p.obj.substance for p in train}
    train_contents = {p.obj.content_substance for p in train}
    r_lo, r_hi = min(p.obj.radius_m for p in train), max(p.obj.radius_m for p in train)
    h_lo, h_hi = min(p.obj.height_m for p in train), max(p.obj.height_m for p in train)
    assert {p.obj.shape for p in train} == {"cylinder"}
    assert {p.obj.shape for p in unseen} == {"cylinder", "box", "cone"}
    for p in unseen:
        o = p.obj
        assert o.substance not in train_walls
        assert o.content_substance == "none" or o.content_substance not in train_contents
        assert not (r_lo <= o.radius_m <= r_hi and h_lo <= o.height_m <= h_hi), o.object_id  # a new size
        assert CONTENT_SUBSTANCES[o.content_substance].unseen or o.content == "empty"
    assert {(p.obj.neck_radius_m < 0.6 * p.obj.radius_m) for p in unseen} == {True, False}  # necks, lids, open
    spots_unseen = {p.placement.name for p in unseen}
    assert not spots_unseen & {p.placement.name for p in plans if p.split == "seen"}
    assert not set(UNSEEN_SPOTS) & (set(EVAL_SPOTS) | set(TRAIN_SPOTS))
    # Seen keeps the training containers, re-filled with training substances
    seen = [p for p in plans if p.split == "seen"]
    assert {p.obj.object_id for p in seen} <= {p.obj.object_id for p in train}
    assert {p.obj.content_substance for p in seen} <= train_contents | {"none"}


def test_flat_panels_are_softer_and_ring_lower_than_a_curved_wall() -> None:
    """Curvature gives a shell membrane stiffness a flat panel lacks: a square body of the same
    half-width, wall and substance pinches more easily and its lowest mode is lower."""
    kw = dict(radius_m=0.03, height_m=0.14, wall_m=2.0e-3, substance="pp")
    cyl = make_container("c", "plastic", "rigid", **kw)
    box = make_container("b", "plastic", "rigid", shape="box", **kw)
    assert box.wall_stiffness_n_m < 0.5 * cyl.wall_stiffness_n_m
    assert box.modes[0].freq_hz < cyl.modes[0].freq_hz


def test_cone_rings_higher_than_a_cylinder_of_its_rim_radius() -> None:
    """A frustum held at its rim (the same width in the gripper and the same height as a cylinder)
    has a smaller mean radius; its equivalent cylinder (mean radius / cos(semi-vertex angle),
    slant length) predicts ring-bending modes (f ~ t / R^2 at low n) well above the cylinder's, and
    a smaller inner volume."""
    r, rb, h, t = 0.038, 0.019, 0.10, 1.5e-3
    cone = make_container("k", "plastic", "rigid", shape="cone", radius_m=r, bottom_radius_m=rb, height_m=h,
                          wall_m=t, substance="pet")
    cyl = make_container("c", "plastic", "rigid", radius_m=r, height_m=h, wall_m=t, substance="pet")
    assert cone.inner_volume_m3() < 0.7 * cyl.inner_volume_m3()
    assert inner_volume("cone", r, 0.0, r, h, t) == pytest.approx(cyl.inner_volume_m3(), rel=1e-9)
    f_cone = sorted(m.freq_hz for m in cone.modes)
    f_cyl = sorted(m.freq_hz for m in cyl.modes)
    assert f_cone[0] > f_cyl[0] and sum(f_cone) > 1.1 * sum(f_cyl)
    assert cone.wall_stiffness_n_m == pytest.approx(cyl.wall_stiffness_n_m)  # pinched at the same rim


def test_rectangular_tank_sloshes_slower_along_its_long_side() -> None:
    box = make_object("r", "plastic", "deformable", "liquid", "half", shape="box", radius_m=0.02, depth_m=0.04,
                      height_m=0.15, wall_m=4e-4, substance="pet")
    (m_x, f_x, _), (m_y, f_y, _) = physics.slosh_modes(box)
    assert f_y < f_x  # y is the long side (2 x 4 cm against 2 x 2 cm)
    L, h = 2 * (0.04 - 4e-4), box.fill_height_m
    assert f_y == pytest.approx(math.sqrt(9.81 * math.pi / L * math.tanh(math.pi * h / L)) / (2 * math.pi), rel=1e-6)
    assert 0 < m_x <= box.content_mass_kg and 0 < m_y <= box.content_mass_kg


def test_lid_with_a_vent_is_a_low_helmholtz_resonator() -> None:
    c = containers()
    open_tub = c["tub-11"]
    lidded = c["tub-12"]
    assert physics.cavity_frequency(lidded) < 0.5 * physics.cavity_frequency(open_tub)


def test_shape_in_spec_strings_and_errors() -> None:
    o = parse_spec("radius=0.03,depth=0.02,height=0.12,material=glass,rigidity=rigid,shape=box")
    assert o.shape == "box" and o.depth_m == pytest.approx(0.02)
    from tactilecli.errors import ConfigError

    with pytest.raises(ConfigError, match="shape='disc'"):
        parse_spec("radius=0.03,height=0.12,material=glass,rigidity=rigid,shape=disc")
    with pytest.raises(ConfigError, match="bottom_radius"):
        parse_spec("radius=0.03,bottom_radius=0.05,height=0.12,material=glass,rigidity=rigid,shape=cone")


def test_half_fill_spread() -> None:
    fr = [p.obj.fill_fraction for p in plan_trials("paper") if p.obj.fill == "half"]
    assert 0.35 <= min(fr) < 0.42 and 0.58 < max(fr) <= 0.65
