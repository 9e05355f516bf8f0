"""Closed-form physics of the synthetic world: the formulas the sensor model is built from.

Each function is a standard textbook result (references in docs/world.md); units SI.
Nothing here reads a label: every input is a geometric or material quantity.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TypedDict

import numpy as np

from tactilecli.world.objects import ObjectSpec

__all__ = [
    "G",
    "SPEED_OF_SOUND",
    "Impact",
    "cavity_frequency",
    "content_modes",
    "granular_params",
    "impact",
    "slosh_damping",
    "slosh_frequency",
    "slosh_mass",
    "squeeze",
]

G = 9.81
SPEED_OF_SOUND = 343.0
XI = 1.8412  # first root of J1'
NECK_LENGTH_M = 0.02

class Surface(TypedDict):
    youngs_pa: float
    poisson: float
    modes: tuple[tuple[float, float, float], ...]


#: Surfaces the container is tapped on: effective modulus (Pa), Poisson ratio, modes
#: (Hz, loss factor, relative gain) of the surface near the contact.
SURFACES: dict[str, Surface] = {
    "table": {"youngs_pa": 11e9, "poisson": 0.35,
              "modes": ((185.0, 0.04, 1.0), (330.0, 0.04, 0.8), (560.0, 0.035, 0.6), (910.0, 0.03, 0.4))},
    "ceramic": {"youngs_pa": 150e9, "poisson": 0.25,
                "modes": ((1480.0, 0.004, 1.0), (2950.0, 0.003, 0.8), (4230.0, 0.003, 0.6), (6350.0, 0.003, 0.4))},
}


def slosh_frequency(radius_m: float, depth_m: float) -> float:
    """First sloshing mode of an upright cylinder (Hz): omega^2 = (g xi / R) tanh(xi h / R)."""
    if depth_m <= 0:
        return 0.0
    w2 = G * XI / radius_m * math.tanh(XI * depth_m / radius_m)
    return math.sqrt(w2) / (2 * math.pi)


def slosh_mass(liquid_mass_kg: float, radius_m: float, depth_m: float) -> float:
    """Mass of the first sloshing mode (Abramson): m1 = m * 2 tanh(xi h/R) / (xi (xi^2-1) h/R)."""
    if depth_m <= 0:
        return 0.0
    hr = depth_m / radius_m
    return liquid_mass_kg * min(1.0, 2.0 * math.tanh(XI * hr) / (XI * (XI**2 - 1.0) * hr))


def slosh_damping(radius_m: float, depth_m: float, viscosity_m2_s: float) -> float:
    """Damping ratio of the first sloshing mode (Stokes boundary layer, Mikishev-Dorozhkin form):
    zeta = 0.83 sqrt(nu / sqrt(g R^3)) * (1 + 0.318/sinh(1.84 h/R) * (1 + (1 - h/R)/cosh(1.84 h/R)))."""
    hr = depth_m / radius_m
    base = 0.83 * math.sqrt(viscosity_m2_s / math.sqrt(G * radius_m**3))
    corr = 1.0 + 0.318 / math.sinh(1.84 * hr) * (1.0 + (1.0 - hr) / math.cosh(1.84 * hr))
    return base * corr


def slosh_modes(spec: ObjectSpec) -> list[tuple[float, float, float]]:
    """(mass kg, frequency Hz, damping ratio) of the first sloshing mode along the container's x
    (across the fingers) and y axes.

    Round bodies: the upright-cylinder mode at the free surface's radius (a frustum's surface
    sets it). Rectangular bodies, tank length L along the axis: omega^2 = (pi g / L) tanh(pi h / L),
    m1 = m 8 tanh(pi h / L) / (pi^3 h / L) (Ibrahim, Liquid Sloshing Dynamics, 2005, ch. 1), damping
    from the same boundary-layer form at R = L / 2."""
    h, m = spec.fill_height_m, spec.content_mass_kg
    hx, hy = spec.surface_half_widths_m(spec.fill_fraction)
    out = []
    for half in (hx, hy):
        if spec.shape == "box":
            L = 2.0 * half
            w2 = G * math.pi / L * math.tanh(math.pi * h / L)
            m1 = m * min(1.0, 8.0 * math.tanh(math.pi * h / L) / (math.pi**3 * h / L))
            out.append((m1, math.sqrt(w2) / (2 * math.pi), slosh_damping(half, h, spec.viscosity_m2_s)))
        else:
            out.append((slosh_mass(m, half, h), slosh_frequency(half, h), slosh_damping(half, h, spec.viscosity_m2_s)))
    return out


def cavity_frequency(spec: ObjectSpec) -> float:
    """Air-cavity resonance above the contents (Hz).

    Open mouth (neck radius > 0.6 R): quarter-wave tube closed at the content surface,
    f = c / (4 (L_air + 0.6 r)). Narrow neck: Helmholtz resonator, f = c/(2 pi) sqrt(A / (V L_eff)),
    V the remaining air volume, L_eff = L_neck + 1.7 r_neck.
    """
    air = max(spec.height_m * (1.0 - spec.fill_fraction), 0.004)
    if spec.neck_radius_m > 0.6 * spec.radius_m:
        return SPEED_OF_SOUND / (4.0 * (air + 0.6 * spec.neck_radius_m))
    area = math.pi * spec.neck_radius_m**2
    volume = max(spec.inner_volume_m3(1.0) - spec.inner_volume_m3(spec.fill_fraction),
                 spec.inner_volume_m3(0.004 / spec.height_m))
    l_eff = spec.neck_length_m + 1.7 * spec.neck_radius_m
    return SPEED_OF_SOUND / (2 * math.pi) * math.sqrt(area / (volume * l_eff))


@dataclass(frozen=True)
class ContentModes:
    """The container's modes as held and filled: freq (Hz), decay (s), gain, each [shape=(M,)]."""

    freq_hz: np.ndarray
    decay_s: np.ndarray
    gain: np.ndarray
    n_circ: np.ndarray


GRIP_LOSS = 1.5e-3  # loss factor the two fingertips add to every wall mode
GRAIN_PACKING = 0.6  # solid fraction of a poured bed of grains (random loose packing ~0.55-0.6)


def grain_diameter_m(spec: ObjectSpec) -> float:
    """Equivalent diameter of one grain (m) from its mass and the solid density (bulk / packing)."""
    rho_s = max(spec.content_density_kg_m3, 1.0) / GRAIN_PACKING
    return (6.0 * spec.grain_mass_kg / (math.pi * rho_s)) ** (1.0 / 3.0)


def grain_wall_loss(spec: ObjectSpec) -> float:
    """Loss factor grains add to the wall modes: friction at grain contacts (internal friction mu),
    more where the wall is wetted by more of the bed (sqrt of the fill) and where more, finer grains
    touch it (contacts per area ~ 1/d^2, weighted weakly: (1 mm / d)^0.25)."""
    d = grain_diameter_m(spec)
    return 0.2 * spec.internal_friction * math.sqrt(spec.fill_fraction) * (1e-3 / max(d, 1e-5)) ** 0.25


def liquid_wall_loss(spec: ObjectSpec) -> float:
    """Loss factor a liquid adds to the wall modes: viscous boundary layer dissipation, growing with
    the wetted fraction and with the viscosity (as nu^0.25 relative to water's 0.01 phi)."""
    return 0.01 * spec.fill_fraction * (spec.viscosity_m2_s / 1.0e-6) ** 0.25


def content_modes(spec: ObjectSpec, grip_loss: float = 1.5e-3) -> ContentModes:
    """Shell modes lowered by the mass the contents add to the wall and damped by the contents.

    Added mass of a liquid on a shell mode of circumferential order n: rho_l R / n per unit of
    wetted area, so f_wet = f_dry / sqrt(1 + phi rho_l R / (n rho_w t)) with phi the wetted fraction.
    Grains add about a third of that mass and a large loss factor (0.15 sqrt(phi)); a solid piece
    touches the wall at points (small extra loss). ``grip_loss``: the loss the fingertips add
    (it varies from grasp to grasp).
    """
    f = np.array([m.freq_hz for m in spec.modes], dtype=np.float64)
    n = np.array([m.n_circ for m in spec.modes], dtype=np.float64)
    tau = np.array([m.decay_s for m in spec.modes], dtype=np.float64)
    gain = np.array([m.gain for m in spec.modes], dtype=np.float64)
    eta = 1.0 / (math.pi * f * tau) + grip_loss
    phi = spec.fill_fraction
    rho_w_t = spec.density_kg_m3 * spec.wall_m
    ratio = np.zeros_like(f)
    if spec.viscosity_m2_s > 0:  # liquid
        ratio = phi * spec.content_density_kg_m3 * spec.inner_radius_m / (n * rho_w_t)
        eta = eta + liquid_wall_loss(spec)
    elif spec.grain_mass_kg > 0:  # granular
        ratio = 0.35 * phi * spec.content_density_kg_m3 * spec.inner_radius_m / (n * rho_w_t)
        eta = eta + grain_wall_loss(spec)
    elif spec.content_mass_kg > 0:  # solid piece
        eta = eta + 0.004
    f_wet = f / np.sqrt(1.0 + ratio)
    gain = gain / np.sqrt(1.0 + ratio)  # heavier modal mass, smaller velocity per impulse
    return ContentModes(f_wet, 1.0 / (math.pi * f_wet * eta), gain, n)


@dataclass(frozen=True)
class Impact:
    """One contact impact: duration (s), impulse (N s), peak force (N), restitution."""

    duration_s: float
    impulse_ns: float
    peak_n: float
    restitution: float


CONTACT_RADIUS_M = 3e-3  # radius of curvature of the container's bottom rim
FINGER_MASS_KG = 0.25  # part of the hand that moves with the container in an impact


def impact(spec: ObjectSpec, velocity_m_s: float, surface: str = "table") -> Impact:
    """Impact of the container's bottom rim on a surface at ``velocity_m_s``.

    Hertz contact time t_h = 2.87 (m^2 / (R E*^2 v))^(1/5) in series with the wall's own
    compliance (a thin wall buckles locally: spring k = 40 x pinch stiffness, t_w = pi sqrt(m/k));
    t_c = sqrt(t_h^2 + t_w^2). A compliant contact lasts longer, peaks lower and loses more
    energy (restitution from 0.6 for a Hertzian contact towards 0.25 for a wall-dominated one).
    """
    v = max(float(velocity_m_s), 1e-4)
    surf = SURFACES[surface]
    e1 = (1 - 0.3**2) / spec.youngs_pa
    e2 = (1 - float(surf["poisson"]) ** 2) / float(surf["youngs_pa"])
    e_star = 1.0 / (e1 + e2)
    m = spec.total_mass_kg + FINGER_MASS_KG
    t_h = 2.87 * (m**2 / (CONTACT_RADIUS_M * e_star**2 * v)) ** 0.2
    k_wall = 40.0 * spec.wall_stiffness_n_m
    t_w = math.pi * math.sqrt(m / k_wall)
    t_c = math.sqrt(t_h**2 + t_w**2)
    share = t_h / t_c
    e = 0.6 * share + 0.25 * (1 - share)
    j = m * v * (1 + e)
    return Impact(t_c, j, math.pi * j / (2 * t_c), e)


def granular_params(spec: ObjectSpec) -> tuple[float, float, float]:
    """(mobile mass kg, natural frequency Hz, damping ratio) of a grain bed.

    Grains move as a friction-damped mass: the fraction free to move grows with the headspace
    (a full jar is packed), the bed's shear stiffness sets a few-Hz mode, inter-grain friction
    gives a damping ratio near 0.5.
    """
    phi = spec.fill_fraction
    mobile = spec.content_mass_kg * (0.06 + 0.6 * (1.0 - phi))
    # the bed sways like a liquid surface whose restoring force friction stiffens: the slosh mode of
    # the bed's free surface times sqrt(1 + mu); friction between grains damps it (zeta ~ 0.8 mu)
    half = min(spec.surface_half_widths_m(phi))
    f = slosh_frequency(half, spec.fill_height_m) * math.sqrt(1.0 + spec.internal_friction)
    zeta = min(0.9, 0.8 * spec.internal_friction)
    return mobile, f, zeta


def squeeze(spec: ObjectSpec, closure_m: np.ndarray, finger_stiffness_n_m: float = 3000.0) -> tuple[np.ndarray, np.ndarray]:
    """Finger force (N) and wall deformation (m) for a gripper closure past first contact (m).

    The fin-ray finger (k_f) and the container (wall pinch stiffness plus what the contents add:
    packed grains resist, a liquid below the brim flows away) are springs in series.
    """
    k_obj = spec.wall_stiffness_n_m
    if spec.grain_mass_kg > 0:  # a packed bed resists as its grains lock by friction
        k_obj += 7000.0 * spec.internal_friction * spec.fill_fraction
    elif spec.content_mass_kg > 0 and spec.viscosity_m2_s == 0:
        k_obj += 2000.0 * spec.fill_fraction  # a piece with play: soft until the wall meets it
    d = np.maximum(closure_m, 0.0)
    force = d / (1.0 / finger_stiffness_n_m + 1.0 / k_obj)
    return force, force / k_obj
