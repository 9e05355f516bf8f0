"""The paper's manipulation tasks (Sec. 4.3, Appendix E): object pools, strategies, success.

Tasks: ``rearrange`` (three objects; top grasp if empty or rigid, side grasp if deformable and
filled; liquid / granular / solid shelf slot by content, the recycle bin if empty: seven
strategies), ``rearrange-coffee`` (three visually identical coffee containers), ``pour``
(empty: top grasp and recycle; filled: side grasp, pour over the sink until empty, recycle) and
``open-box`` (of four identical boxes open the heavy one; a parallel-gripper version of the
paper's four-finger DeltaHand task: the gripper pulls the tray out by a knob).

Every object is a synthetic-world object (``tactilecli.world.objects.ObjectSpec``) drawn from
the world's catalogue: the same container instance, refilled, is what makes objects visually
identical while their strategies differ. Unseen objects follow the paper: new container
instances, and seen containers with contents or fill levels absent from the demonstrations.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from tactilecli.errors import ConfigError
from tactilecli.scenes._spec import SceneObjectSpec, scene_spec
from tactilecli.scenes.build import BOX_SIZE
from tactilecli.scenes.layout import SPAWN, region_of
from tactilecli.scenes.sim import SceneSim
from tactilecli.world import catalogue
from tactilecli.world import objects as world_objects
from tactilecli.world.objects import ObjectSpec

__all__ = [
    "OBJECT_SETS",
    "STRATEGIES",
    "TASKS",
    "EpisodeResult",
    "TaskSpec",
    "check_episode",
    "expected_strategy",
    "object_pool",
    "sample_objects",
    "task_spec",
]

TASKS: tuple[str, ...] = ("rearrange", "rearrange-coffee", "pour", "open-box")
OBJECT_SETS: tuple[str, ...] = ("seen", "unseen")

#: Strategy names per task. Rearrangement: ``<grasp>_<place>`` (the paper's seven).
STRATEGIES: dict[str, tuple[str, ...]] = {
    "rearrange": ("top_liquid", "top_granular", "top_solid", "top_recycle", "side_liquid", "side_granular",
                  "side_solid"),
    "pour": ("top_recycle", "side_pour_recycle"),
    "open-box": ("open", "skip"),
}
STRATEGIES["rearrange-coffee"] = STRATEGIES["rearrange"]

#: Largest body diameter the FR3 hand (80 mm stroke) can close on with a 12 mm squeeze margin.
MAX_GRASP_DIAMETER_M = 0.072


@dataclass(frozen=True)
class TaskSpec:
    """n_objects per episode, the furniture the scene needs, steps of idle at a segment's end."""

    name: str
    n_objects: int
    furniture: tuple[str, ...]
    idle_steps: int = 40  # >= a policy's chunk of 32: whole chunks of "hold" are demonstrated


_TASKS = {
    "rearrange": TaskSpec("rearrange", 3, ("shelf", "bin")),
    "rearrange-coffee": TaskSpec("rearrange-coffee", 3, ("shelf", "bin")),
    "pour": TaskSpec("pour", 1, ("bin", "sink")),
    "open-box": TaskSpec("open-box", 4, ()),
}


def task_spec(task: str) -> TaskSpec:
    if task not in _TASKS:
        raise ConfigError(f"task {task!r}: expected one of {', '.join(TASKS)}")
    return _TASKS[task]


def _check_objects(objects: str) -> None:
    if objects not in OBJECT_SETS:
        raise ConfigError(f"--objects {objects!r}: expected one of {', '.join(OBJECT_SETS)}")


def expected_strategy(task: str, spec: SceneObjectSpec) -> str:
    """The right strategy for ``spec`` in ``task``, from its hidden properties."""
    if task in ("rearrange", "rearrange-coffee"):
        if spec.content == "empty":
            return "top_recycle"
        grasp = "side" if spec.rigidity == "deformable" else "top"
        return f"{grasp}_{spec.content}"
    if task == "pour":
        return "top_recycle" if spec.content == "empty" else "side_pour_recycle"
    if task == "open-box":
        return "open" if spec.content != "empty" else "skip"
    raise ConfigError(f"task {task!r}: expected one of {', '.join(TASKS)}")


# ---------------------------------------------------------------------------------------- pools

_SEEN_REARRANGE = ("jar-01", "tin-02", "tub-04", "bottle-01", "bottle-02")
#: the unseen designs that fit the 72 mm gripper (tub-11 and can-11 are 78-79 mm across)
_UNSEEN_REARRANGE_NEW = ("bottle-11", "jar-11", "tub-12")
_ALL_CONFIGS = (("empty", "empty"), ("solid", "half"), ("solid", "full"), ("granular", "half"),
                ("granular", "full"), ("liquid", "half"), ("liquid", "full"))
#: Coffee containers: one look, three hidden make-ups (id -> material, rigidity).
_COFFEE = {"coffee-01": ("metal", "rigid"), "coffee-02": ("metal", "deformable"), "coffee-03": ("plastic", "rigid")}
_COFFEE_SEEN = {"coffee-01": (("empty", "empty"), ("granular", "full")),
                "coffee-02": (("empty", "empty"), ("granular", "half")),
                "coffee-03": (("solid", "full"), ("liquid", "half"))}
_COFFEE_UNSEEN = {"coffee-01": (("liquid", "full"),), "coffee-02": (("liquid", "half"), ("solid", "half")),
                  "coffee-03": (("empty", "empty"), ("granular", "half"))}
_POUR_SEEN = ("tin-02", "tub-04")
_POUR_UNSEEN_NEW = ("tub-12",)


def _catalogue_configs(cid: str) -> tuple[tuple[str, str], ...]:
    out = []
    for name in catalogue.default_objects():
        if name.startswith(cid + ":"):
            content, fill = name.split(":", 1)[1].split("-")
            out.append((content, fill))
    return tuple(sorted(set(out)))


def _filled(container: ObjectSpec, content: str, fill: str) -> ObjectSpec:
    return world_objects.fill_container(container, content, fill, seed=catalogue.CATALOGUE_SEED)


def _as_scene(obj: object, visual_key: str, shape: str = "cylinder") -> SceneObjectSpec:
    base = scene_spec(obj)
    oid = f"{base.object_id}:{base.content}-{base.fill}"
    return SceneObjectSpec(**{**base.__dict__, "object_id": oid, "visual_key": visual_key, "shape": shape})


@functools.cache
def object_pool(task: str, objects: str) -> tuple[SceneObjectSpec, ...]:
    """Every (container, contents) the task draws from for ``objects`` = ``seen`` | ``unseen``."""
    task_spec(task)
    _check_objects(objects)
    seed = catalogue.CATALOGUE_SEED
    containers = catalogue.containers()
    out: list[SceneObjectSpec] = []
    if task == "rearrange":
        if objects == "seen":
            for cid in _SEEN_REARRANGE:
                out += [_as_scene(_filled(containers[cid], c, f), cid) for c, f in _catalogue_configs(cid)]
        else:
            for cid in _UNSEEN_REARRANGE_NEW:
                out += [_as_scene(_filled(containers[cid], c, f), cid) for c, f in _catalogue_configs(cid)]
            for cid in _SEEN_REARRANGE:
                seen = set(_catalogue_configs(cid))
                for c, f in _ALL_CONFIGS:
                    if (c, f) not in seen:
                        out.append(_as_scene(_filled(containers[cid], c, f), cid))
    elif task == "rearrange-coffee":
        table = _COFFEE_SEEN if objects == "seen" else _COFFEE_UNSEEN
        for cid, (material, rigidity) in _COFFEE.items():
            shell = world_objects.make_container(cid, material, rigidity, seed=seed,
                                                 radius_m=0.036, height_m=0.14)
            out += [_as_scene(_filled(shell, c, f), "coffee") for c, f in table[cid]]
    elif task == "pour":
        pairs: list[tuple[str, str, str]] = []
        if objects == "seen":
            pairs = [(cid, c, f) for cid in _POUR_SEEN for c, f in (("empty", "empty"), ("liquid", "full"))]
        else:
            pairs = [(cid, c, f) for cid in _POUR_UNSEEN_NEW for c, f in (("empty", "empty"), ("liquid", "full"))]
            pairs += [(cid, "liquid", "half") for cid in _POUR_SEEN]
        for cid, c, f in pairs:
            out.append(_as_scene(_filled(containers[cid], c, f), cid))
    else:  # open-box: identical boxes; heavy ones hold screws (the world's "stone" solid stands in)
        hx, hy, hz = BOX_SIZE
        for k in range(2 if objects == "seen" else 1):
            bid = f"box-{k + 1:02d}" if objects == "seen" else "box-11"
            shell = world_objects.make_container(bid, "plastic", "rigid", seed=seed,
                                                 radius_m=round(min(hx, hy), 4), height_m=round(2 * hz, 4))
            for c, f in (("empty", "empty"), ("solid", "full")):
                filled = world_objects.fill_container(shell, c, f, substance=None if c == "empty" else "stone",
                                                      seed=seed)
                out.append(_as_scene(filled, bid, shape="box"))
    too_wide = [o.object_id for o in out if o.shape == "cylinder" and 2 * o.radius_m > MAX_GRASP_DIAMETER_M]
    if too_wide:
        raise ConfigError(f"task {task}: objects {too_wide} are wider than the gripper ({MAX_GRASP_DIAMETER_M} m)")
    return tuple(out)


def sample_objects(task: str, objects: str, rng: np.random.Generator) -> list[tuple[SceneObjectSpec, np.ndarray, float]]:
    """One episode's objects with randomised placements: (spec, body-centre xyz (3,) m, yaw rad)."""
    ts = task_spec(task)
    pool = object_pool(task, objects)
    if task == "open-box":
        boxes = sorted({o.visual_key for o in pool})
        key = boxes[int(rng.integers(len(boxes)))]
        empty = next(o for o in pool if o.visual_key == key and o.content == "empty")
        heavy = next(o for o in pool if o.visual_key == key and o.content != "empty")
        heavy_at = int(rng.integers(4))
        specs = [heavy if k == heavy_at else empty for k in range(4)]
        ys = np.array([-0.24, -0.08, 0.08, 0.24]) + rng.uniform(-0.01, 0.01, 4)
        x = 0.55 + float(rng.uniform(-0.02, 0.02))
        return [(s, np.array([x, float(y), BOX_SIZE[2] + 0.001]), 0.0) for s, y in zip(specs, ys)]
    chosen: list[SceneObjectSpec] = []
    if task == "rearrange-coffee":
        by_container: dict[str, list[SceneObjectSpec]] = {}
        for o in pool:
            by_container.setdefault(o.object_id.split(":")[0], []).append(o)
        for cid in sorted(by_container):
            options = by_container[cid]
            chosen.append(options[int(rng.integers(len(options)))])
        order = rng.permutation(len(chosen))
        chosen = [chosen[i] for i in order]
    else:
        used: set[str] = set()
        places: dict[str, int] = {}
        for i in rng.permutation(len(pool)):
            cid = pool[i].object_id.split(":")[0]
            place = expected_strategy(task, pool[i]).split("_")[-1]
            # distinct containers; a shelf slot takes at most two objects
            if cid in used or (place != "recycle" and places.get(place, 0) >= 2):
                continue
            used.add(cid)
            places[place] = places.get(place, 0) + 1
            chosen.append(pool[i])
            if len(chosen) == ts.n_objects:
                break
    if len(chosen) < ts.n_objects:
        raise ConfigError(f"task {task} --objects {objects}: pool holds {len(chosen)} containers, "
                          f"need {ts.n_objects}")
    placed: list[tuple[SceneObjectSpec, np.ndarray, float]] = []
    (x0, x1), (y0, y1) = SPAWN
    if ts.n_objects == 3:
        # Three lanes across the table (left to right), jittered: objects never touch.
        lanes = np.linspace(y0, y1, 3)
        for spec, y in zip(chosen, lanes):
            xy = np.array([rng.uniform(x0, x1), y + rng.uniform(-0.015, 0.015)])
            placed.append((spec, np.array([xy[0], xy[1], spec.height_m / 2 + 0.001]), float(rng.uniform(-np.pi, np.pi))))
    else:
        spec = chosen[0]
        xy = np.array([rng.uniform(x0, x1), rng.uniform(-0.15, 0.1)])
        placed.append((spec, np.array([xy[0], xy[1], spec.height_m / 2 + 0.001]), float(rng.uniform(-np.pi, np.pi))))
    return placed


# ---------------------------------------------------------------------------------------- success


@dataclass
class EpisodeResult:
    """Decision and overall success of one episode, and why each object did or did not succeed."""

    decision_success: bool
    overall_success: bool
    per_object: list[dict[str, object]] = field(default_factory=list)


def _events_for(sim: SceneSim, i: int) -> list[dict[str, object]]:
    return [e for e in sim.grasp.history if e["object"] == i]


def _attempted_rearrange(sim: SceneSim, i: int) -> str:
    """``<approach>_<region>``: the hand's approach axis at the first close near object ``i`` and
    the region under the hand at the first open after it (``none`` where there was none)."""
    close = sim.attempts.first_close(i)
    if close is None:
        return "none_none"
    opened = sim.attempts.open_after(close)
    return f"{close['kind']}_{opened['region'] if opened is not None else 'none'}"


def _rest_ok(sim: SceneSim, i: int) -> bool:
    return sim.object_speed(i) < 0.05 and sim.grasp.index != i


def _rearrange_object(task: str, sim: SceneSim, i: int, initial_xyz: np.ndarray) -> dict[str, object]:
    spec = sim.specs[i]
    expected = expected_strategy(task, spec)
    exp_grasp, exp_place = expected.split("_", 1)
    events = _events_for(sim, i)
    grasps = [e for e in events if e["event"] == "grasp"]
    lets_go = [e for e in events if e["event"] in ("opened", "slipped")]
    pos, _ = sim.object_pose(i)
    final_region = region_of(pos[:2])
    grasp_kind = str(grasps[0]["kind"]) if grasps else "none"
    if lets_go:
        last = lets_go[-1]
        tcp = np.asarray(last["tcp"], dtype=float)
        release_region = region_of(tcp[:2], margin=0.03) if last["event"] == "opened" else final_region
        if last["event"] == "slipped":
            # A slip is an execution failure; the decision is where the policy was carrying it to,
            # which the state cannot tell: count the place decision as the object's final region
            # only if it was let go there, else as not decided.
            release_region = "none"
    else:
        release_region = "none"
    held = f"{grasp_kind}_{release_region}"
    executed = _attempted_rearrange(sim, i)
    decision_ok = executed == expected
    tilt = sim.tilt(i)
    success = False
    if not grasps:
        moved = float(np.linalg.norm(pos[:2] - initial_xyz[:2]))
        reason = f"never grasped (moved {moved:.2f} m)" if moved > 0.02 else "never grasped"
    elif sim.grasp.index == i:
        reason = "still held in the gripper"
    elif grasp_kind != exp_grasp:
        reason = f"wrong grasp: {grasp_kind}, expected {exp_grasp}"
    elif any(e["event"] == "slipped" for e in events) and final_region != exp_place:
        slip = next(e for e in events if e["event"] == "slipped")
        phase = "lift" if float(np.asarray(slip["tcp"])[2]) < initial_xyz[2] + spec.height_m / 2 + 0.06 else "transport"
        reason = f"slipped from a {slip['kind']} grasp during {phase} (load {slip.get('load_n')} N > capacity {slip.get('capacity_n')} N)"
    elif release_region != exp_place:
        reason = f"wrong place: released over {release_region}, expected {exp_place}"
    elif final_region != exp_place:
        reason = f"missed the {exp_place} {'bin' if exp_place == 'recycle' else 'slot'}: came to rest on {final_region}"
    elif exp_place != "recycle" and tilt > 0.6:
        reason = f"fell over in the {exp_place} slot (tilt {np.degrees(tilt):.0f} deg)"
    elif not _rest_ok(sim, i):
        reason = "not at rest at the end of the episode"
    elif not decision_ok:
        reason = f"first attempt {executed}, expected {expected} (then recovered)"
    else:
        success, reason = True, "ok"
    return {"object_id": spec.object_id, "expected_strategy": expected, "executed_strategy": executed,
            "held_strategy": held, "decision": bool(decision_ok), "success": bool(success and decision_ok),
            "reason": reason, "close": sim.attempts.nearest_close(i)}


def _pour_object(sim: SceneSim, i: int) -> dict[str, object]:
    spec = sim.specs[i]
    expected = expected_strategy("pour", spec)
    events = _events_for(sim, i)
    grasps = [e for e in events if e["event"] == "grasp"]
    grasp_kind = str(grasps[0]["kind"]) if grasps else "none"
    # Did the policy pour? Tilted past 45 degrees over the sink while held (content or not).
    poured = bool(sim.pour_attempted[i])
    pos, _ = sim.object_pose(i)
    final_region = region_of(pos[:2])
    held = f"{grasp_kind}_pour_recycle" if poured else f"{grasp_kind}_recycle"
    close = sim.attempts.first_close(i)
    attempted_kind = str(close["kind"]) if close is not None else "none"
    tilted = poured or sim.attempts.tilted_over_sink[i]
    executed = f"{attempted_kind}_pour_recycle" if tilted else f"{attempted_kind}_recycle"
    decision_ok = executed == expected
    left = float(sim.content_left[i])
    initial = spec.content_mass_kg
    success = False
    if not grasps:
        reason = "never grasped"
    elif sim.grasp.index == i:
        reason = "still held in the gripper"
    elif held != expected:
        reason = f"wrong strategy: {held}, expected {expected}"
    elif not decision_ok:
        reason = f"first attempt {executed}, expected {expected} (then recovered)"
    elif any(e["event"] == "slipped" for e in events) and final_region != "recycle":
        reason = f"slipped from a {grasp_kind} grasp"
    elif initial > 0 and left > 0.05 * initial:
        reason = f"pour stopped short: {100 * left / initial:.0f}% of the content left"
    elif initial > 0 and sim.spilled_kg[i] > 0.1 * initial:
        reason = f"spilled {100 * sim.spilled_kg[i] / initial:.0f}% outside the sink"
    elif final_region != "recycle":
        reason = f"missed the recycle bin: came to rest on {final_region}"
    else:
        success, reason = True, "ok"
    return {"object_id": spec.object_id, "expected_strategy": expected, "executed_strategy": executed,
            "held_strategy": held, "decision": bool(decision_ok), "success": bool(success), "reason": reason,
            "close": sim.attempts.nearest_close(i)}


def _box_object(sim: SceneSim, i: int, initial_xyz: np.ndarray) -> dict[str, object]:
    spec = sim.specs[i]
    expected = expected_strategy("open-box", spec)
    events = _events_for(sim, i)
    opening = sim.tray_opening(i)
    touched = sim.attempts.first_close(i) is not None or bool(events) or opening > 0.01
    executed = "open" if touched else "skip"
    decision_ok = executed == expected
    pos, _ = sim.object_pose(i)
    moved = float(np.linalg.norm(pos[:2] - initial_xyz[:2]))
    success = False
    if not decision_ok:
        reason = f"wrong decision: {executed}, expected {expected}"
    elif expected == "skip":
        success, reason = (moved < 0.03, "ok") if moved < 0.03 else (False, f"pushed the box {moved:.2f} m")
    elif opening < 0.06:
        slipped = any(e["event"] == "slipped" for e in events)
        reason = ("knob slipped from the gripper; " if slipped else "") + f"tray opened only {opening * 100:.1f} cm"
    elif moved > 0.05:
        reason = f"dragged the box {moved:.2f} m instead of opening it"
    else:
        success, reason = True, "ok"
    return {"object_id": spec.object_id, "expected_strategy": expected, "executed_strategy": executed,
            "decision": bool(decision_ok), "success": bool(success), "reason": reason,
            "close": sim.attempts.nearest_close(i)}


def check_episode(task: str, sim: SceneSim, initial: Sequence[np.ndarray]) -> EpisodeResult:
    """Judge the episode from the simulation state (and the grasp model's event history)."""
    task_spec(task)
    per: list[dict[str, object]] = []
    if sim.unstable:
        per = [{"object_id": s.object_id, "expected_strategy": expected_strategy(task, s), "executed_strategy": "none",
                "decision": False, "success": False, "reason": "simulation diverged (unstable contact)"}
               for s in sim.specs]
        return EpisodeResult(False, False, per)
    for i in range(len(sim.specs)):
        if task in ("rearrange", "rearrange-coffee"):
            per.append(_rearrange_object(task, sim, i, initial[i]))
        elif task == "pour":
            per.append(_pour_object(sim, i))
        else:
            per.append(_box_object(sim, i, initial[i]))
    return EpisodeResult(decision_success=all(bool(p["decision"]) for p in per),
                         overall_success=all(bool(p["success"]) for p in per), per_object=per)



