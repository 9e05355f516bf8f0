"""The paper's object pools (Appendix A, tables train_configs, eval_configs, axis_dist_all).

- Training pool: 14 container instances, 23 attribute configurations, 136 trials with the
  paper's per-configuration counts. Within a (material, rigidity) group the trials of every
  configuration are spread round-robin over the group's containers, so a container appears
  under several configurations (the paper re-fills its containers to stop identity shortcuts).
- Seen: 5 training containers at 3 new placements, 9 configurations x 3 = 27 trials.
- Unseen: 5 new container instances (new draws of geometry, wall substance and modes, not
  noisy copies), the same 9 configurations x 3 = 27 trials.

Every trial re-fills its container (the content substance - water or juice, pasta, beans or
rice, a wood block, a rubber ball or a stone - and the exact fill level are drawn per trial).
Placement (where the object stands on the table, where the gripper holds it, how the fingertip
microphones couple) is a nuisance: training placements come from one set of table spots, the
evaluation sets from three new spots.
"""

from __future__ import annotations

import functools
import hashlib
from collections import Counter
from dataclasses import dataclass

import numpy as np

from tactilecli.world.objects import ObjectSpec, fill_container, make_container

__all__ = [
    "axis_distribution",
    "EVAL_CONFIGS",
    "TRAIN_CONFIGS",
    "Placement",
    "TrialPlan",
    "containers",
    "default_objects",
    "plan_trials",
]

Config = tuple[str, str, str, str]  # content, fill, material, rigidity

#: Table train_configs: (content, fill, material, rigidity) -> trials.
TRAIN_CONFIGS: dict[Config, int] = {
    ("empty", "empty", "glass", "rigid"): 5,
    ("empty", "empty", "metal", "deformable"): 5,
    ("empty", "empty", "plastic", "deformable"): 8,
    ("empty", "empty", "plastic", "rigid"): 12,
    ("granular", "full", "glass", "rigid"): 4,
    ("granular", "full", "metal", "rigid"): 5,
    ("granular", "full", "plastic", "rigid"): 5,
    ("granular", "half", "glass", "rigid"): 5,
    ("granular", "half", "metal", "deformable"): 7,
    ("granular", "half", "metal", "rigid"): 4,
    ("granular", "half", "plastic", "deformable"): 4,
    ("granular", "half", "plastic", "rigid"): 8,
    ("liquid", "full", "metal", "rigid"): 6,
    ("liquid", "full", "plastic", "rigid"): 5,
    ("liquid", "half", "glass", "rigid"): 5,
    ("liquid", "half", "metal", "deformable"): 5,
    ("liquid", "half", "metal", "rigid"): 5,
    ("liquid", "half", "plastic", "deformable"): 4,
    ("liquid", "half", "plastic", "rigid"): 8,
    ("solid", "full", "glass", "rigid"): 5,
    ("solid", "full", "metal", "rigid"): 5,
    ("solid", "full", "plastic", "rigid"): 12,
    ("solid", "half", "metal", "deformable"): 4,
}

#: Table eval_configs: configuration -> (seen container, unseen container); 3 trials each.
EVAL_CONFIGS: dict[Config, tuple[str, str]] = {
    ("empty", "empty", "glass", "rigid"): ("jar-01", "jar-11"),
    ("empty", "empty", "metal", "deformable"): ("can-01", "can-11"),
    ("empty", "empty", "plastic", "deformable"): ("bottle-01", "bottle-11"),
    ("empty", "empty", "plastic", "rigid"): ("tub-01", "tub-11"),
    ("granular", "full", "glass", "rigid"): ("jar-01", "jar-11"),
    ("granular", "half", "metal", "deformable"): ("can-01", "can-11"),
    ("granular", "half", "plastic", "rigid"): ("tub-01", "tub-11"),
    ("liquid", "full", "plastic", "rigid"): ("tub-02", "tub-12"),
    ("liquid", "half", "plastic", "deformable"): ("bottle-01", "bottle-11"),
}
EVAL_TRIALS_PER_CONFIG = 3

#: Container instances: id -> (material, rigidity). Training 01..0x, unseen 11..
_TRAIN_CONTAINERS: dict[str, tuple[str, str]] = {
    "jar-01": ("glass", "rigid"), "jar-02": ("glass", "rigid"),
    "can-01": ("metal", "deformable"), "can-02": ("metal", "deformable"),
    "tin-01": ("metal", "rigid"), "tin-02": ("metal", "rigid"), "tin-03": ("metal", "rigid"),
    "bottle-01": ("plastic", "deformable"), "bottle-02": ("plastic", "deformable"),
    "tub-01": ("plastic", "rigid"), "tub-02": ("plastic", "rigid"), "tub-03": ("plastic", "rigid"),
    "tub-04": ("plastic", "rigid"), "tub-05": ("plastic", "rigid"),
}
_UNSEEN_CONTAINERS: dict[str, tuple[str, str]] = {
    "jar-11": ("glass", "rigid"), "can-11": ("metal", "deformable"), "bottle-11": ("plastic", "deformable"),
    "tub-11": ("plastic", "rigid"), "tub-12": ("plastic", "rigid"),
}
CATALOGUE_SEED = "tactilecli-world-v1"

#: The unseen containers are drawn from shifted priors (docs/world.md, "Unseen objects"): other
#: body shapes (their own mode families), sizes outside the training ranges (radius 26-38 mm,
#: height 10-18 cm), other necks and lids, wall substances training never saw; they are filled
#: with content substances training never saw.
_UNSEEN_DESIGN: dict[str, dict[str, object]] = {
    # a tall, narrow square jar of aluminosilicate glass with a narrow mouth
    "jar-11": {"shape": "box", "substance": "aluminosilicate", "radius_m": 0.0235, "depth_m": 0.0235,
               "height_m": 0.20, "wall_m": 3.5e-3, "neck_radius_m": 0.0115, "neck_length_m": 0.015},
    # a short, wide tinplate-steel can closed by a lid with a drinking opening
    "can-11": {"substance": "tinplate", "radius_m": 0.0395, "height_m": 0.085, "wall_m": 0.10e-3,
               "neck_radius_m": 0.008, "neck_length_m": 0.002},
    # a tall rectangular LDPE squeeze bottle with a long neck
    "bottle-11": {"shape": "box", "substance": "ldpe", "radius_m": 0.024, "depth_m": 0.040, "height_m": 0.19,
                  "wall_m": 0.5e-3, "neck_radius_m": 0.011, "neck_length_m": 0.03},
    # a low conical polystyrene tub (a cup widening to its rim), open
    "tub-11": {"shape": "cone", "substance": "polystyrene", "radius_m": 0.039, "bottom_radius_m": 0.028,
               "height_m": 0.075, "wall_m": 1.6e-3, "neck_radius_m": 0.036},
    # a tall, narrow square PVC container under a screw lid with a small vent
    "tub-12": {"shape": "box", "substance": "pvc", "radius_m": 0.0245, "depth_m": 0.0245, "height_m": 0.21,
               "wall_m": 2.2e-3, "neck_radius_m": 0.003, "neck_length_m": 0.004},
}


@dataclass(frozen=True)
class Placement:
    """Where one trial happens. table_x_m/table_y_m: object position on the table (m, robot base
    frame); grasp_depth_m: how far below the rim the fingertips hold the container (m);
    mic_phase_rad: angle of the fingertip line on the container (mode-shape coupling)."""

    name: str
    table_x_m: float
    table_y_m: float
    grasp_depth_m: float
    mic_phase_rad: float

    def to_dict(self) -> dict[str, float | str]:
        return {"name": self.name, "table_x_m": self.table_x_m, "table_y_m": self.table_y_m,
                "grasp_depth_m": self.grasp_depth_m, "mic_phase_rad": self.mic_phase_rad}

    @classmethod
    def from_dict(cls, d: dict[str, float | str]) -> Placement:
        return cls(str(d["name"]), float(d["table_x_m"]), float(d["table_y_m"]), float(d["grasp_depth_m"]),
                   float(d["mic_phase_rad"]))


@dataclass(frozen=True)
class TrialPlan:
    """One trial of the benchmark: split, id, object (container + contents), placement, seed."""

    split: str
    trial_id: str
    obj: ObjectSpec
    placement: Placement
    seed: int


#: Table spots (x, y) in m: training spots and the three new evaluation spots.
TRAIN_SPOTS = ((0.50, -0.10), (0.55, 0.00), (0.45, 0.05), (0.52, 0.12))
EVAL_SPOTS = ((0.60, -0.05), (0.42, -0.12), (0.58, 0.10))
#: Unseen trials stand on spots neither training nor Seen uses.
UNSEEN_SPOTS = ((0.62, 0.15), (0.40, 0.09), (0.57, -0.17))


def _seed(*keys: object) -> int:
    return int.from_bytes(hashlib.sha256("|".join(map(str, keys)).encode()).digest()[:4], "little")


def trial_id(split: str, cid: str, config: Config, k: int) -> str:
    """A neutral trial id: the split and a hash of (container, configuration, repetition).

    Neither the container family nor any class word is in it (file names carry no label; the
    labels live in the ``tactilecli.object`` record only)."""
    digest = hashlib.sha256("|".join((CATALOGUE_SEED, "trial", split, cid, *config, str(k))).encode()).hexdigest()
    return f"{split}-{digest[:10]}"


def placement(spot: tuple[float, float], name: str, key: object) -> Placement:
    """A placement at a table spot with a jittered position, grasp depth and microphone phase."""
    rng = np.random.default_rng(_seed("placement", name, key))
    return Placement(name, round(spot[0] + float(rng.normal(0, 0.01)), 4),
                     round(spot[1] + float(rng.normal(0, 0.01)), 4), round(float(rng.uniform(0.015, 0.035)), 4),
                     round(float(rng.uniform(0, np.pi)), 4))


@functools.lru_cache(maxsize=1)
def containers() -> dict[str, ObjectSpec]:
    """Every container instance (empty), training then unseen, by id."""
    out = {}
    for cid, (mat, rig) in {**_TRAIN_CONTAINERS, **_UNSEEN_CONTAINERS}.items():
        out[cid] = make_container(cid, mat, rig, seed=CATALOGUE_SEED, **_UNSEEN_DESIGN.get(cid, {}))  # type: ignore[arg-type]  # design keywords of mixed types
    return out


def _config_object(cid: str, config: Config, refill: str | None = None) -> ObjectSpec:
    """A container with a configuration's contents. ``refill`` (a trial id) re-draws the content
    substance and the exact fill level, as when the container is emptied and filled again."""
    content, fill, _, _ = config
    return fill_container(containers()[cid], content, fill, seed=refill or CATALOGUE_SEED,
                          unseen=cid in _UNSEEN_CONTAINERS)


def _train_assignment() -> list[tuple[Config, str]]:
    """(configuration, container) for each of the 136 training trials, in table order."""
    groups: dict[tuple[str, str], list[str]] = {}
    for cid, mr in _TRAIN_CONTAINERS.items():
        groups.setdefault(mr, []).append(cid)
    out: list[tuple[Config, str]] = []
    offsets: Counter[tuple[str, str]] = Counter()
    for config, n in TRAIN_CONFIGS.items():
        group = groups[(config[2], config[3])]
        for j in range(n):
            out.append((config, group[(j + offsets[(config[2], config[3])]) % len(group)]))
        offsets[(config[2], config[3])] += n
    return out


@functools.lru_cache(maxsize=1)
def default_objects() -> dict[str, ObjectSpec]:
    """Catalogue objects by SPEC name: ``<container>`` (its first configuration) and
    ``<container>:<content>-<fill>`` for every configuration it takes in the benchmark."""
    out: dict[str, ObjectSpec] = {}
    pairs = [(cid, cfg) for cfg, cid in _train_assignment()]
    pairs += [(cid, cfg) for cfg, (s, u) in EVAL_CONFIGS.items() for cid in (s, u)]
    for cid, cfg in pairs:
        name = f"{cid}:{cfg[0]}-{cfg[1]}"
        if name not in out:
            out[name] = _config_object(cid, cfg)
            out.setdefault(cid, out[name])
    return dict(sorted(out.items()))


def plan_trials(preset: str = "paper", seed: int = 0, *, train_per_config: int | None = None) -> list[TrialPlan]:
    """Every trial of the benchmark, train then seen then unseen.

    ``preset="paper"``: the paper's 136 + 27 + 27 trials. ``preset="small"``: the same
    containers, configurations and evaluation sets with 2 training trials per configuration
    (46). ``train_per_config`` overrides the training count per configuration.
    """
    from tactilecli.errors import ConfigError

    if preset not in ("paper", "small"):
        raise ConfigError(f"--preset {preset!r}: expected 'small' or 'paper'")
    if train_per_config is None and preset == "small":
        train_per_config = 2
    plans: list[TrialPlan] = []
    per_config: Counter[Config] = Counter()
    for config, cid in _train_assignment():
        k = per_config[config]
        per_config[config] += 1
        if train_per_config is not None and k >= train_per_config:
            continue
        tid = trial_id("train", cid, config, k)
        spot = TRAIN_SPOTS[_seed("spot", tid) % len(TRAIN_SPOTS)]
        plans.append(TrialPlan("train", tid, _config_object(cid, config, tid), placement(spot, f"train-{spot}", tid),
                               _seed(seed, tid)))
    for split, which in (("seen", 0), ("unseen", 1)):
        for config, pair in EVAL_CONFIGS.items():
            cid = pair[which]
            for k in range(EVAL_TRIALS_PER_CONFIG):
                tid = trial_id(split, cid, config, k)
                spot = (EVAL_SPOTS if split == "seen" else UNSEEN_SPOTS)[k]
                plans.append(TrialPlan(split, tid, _config_object(cid, config, tid),
                                       placement(spot, f"{split}-{k}", tid), _seed(seed, tid)))
    return plans


def axis_distribution(plans: list[TrialPlan]) -> dict[str, dict[str, dict[str, int]]]:
    """Per split, per axis, the count of trials per class (table axis_dist_all)."""
    out: dict[str, dict[str, dict[str, int]]] = {}
    for p in plans:
        split = out.setdefault(p.split, {})
        for axis in ("content", "fill", "material", "rigidity"):
            c = split.setdefault(axis, {})
            value = getattr(p.obj, axis)
            c[value] = c.get(value, 0) + 1
    return out
