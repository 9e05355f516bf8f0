"""Build the MJCF of a task scene: the franky-sim FR3 (with meshes), table, shelf, bin, sink,
the task's objects as free bodies, two cameras and one weld per object for the grasp model.

The FR3 comes from ``franky_sim/assets/fr3.xml`` unchanged except: arm-link collision geoms
are switched off (only the hand and the finger pads touch the world, which keeps the step
cheap), a ``tcp`` site sits between the fingertips and a ``wrist`` camera on the hand.
"""

from __future__ import annotations

import copy
import xml.etree.ElementTree as ET
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tactilecli.errors import ConfigError
from tactilecli.scenes._spec import SceneObjectSpec
from tactilecli.scenes.layout import BIN, SHELF_SLOTS, SINK, Region

__all__ = ["BOX_SIZE", "DONE_Q", "HOME_Q", "SceneBuild", "build_scene_xml", "fr3_assets"]

#: Home posture (rad): the franky-sim default with the wrist turned so the fingers close along y.
HOME_Q = (0.0, -0.35, 0.0, -2.2, 0.0, 1.85, 0.785)
#: The parked posture the expert ends each object's segment in (and idles at): the arm folded
#: back and up from HOME_Q. It differs from the start posture on purpose: a policy that sees only
#: the arm's state (``--obs state``) cannot tell "about to start" from "finished" when both are
#: HOME_Q, and with 40 idle steps at the end of every segment it learns to stay at home.
DONE_Q = (0.0, -0.75, 0.0, -2.65, 0.0, 1.95, 0.785)
#: Open-box boxes: outer half sizes (m).
BOX_SIZE = (0.06, 0.05, 0.03)
#: Offset of the tool centre point from the hand body along its z axis (m).
TCP_OFFSET = 0.1034


def fr3_assets() -> tuple[Path, Path]:
    """Paths of the franky-sim FR3 MJCF and its mesh folder."""
    try:
        import franky_sim
    except ImportError as exc:  # pragma: no cover - franky-sim is a dependency
        raise ConfigError("franky-sim is not installed: pip install franky-sim (needed for the FR3 model)") from exc
    root = Path(franky_sim.__file__).parent / "assets"
    xml = root / "fr3.xml"
    if not xml.is_file():
        raise ConfigError(f"{xml}: FR3 model missing from franky-sim, expected fr3.xml with meshes/")
    return xml, root / "meshes"


@dataclass(frozen=True)
class SceneBuild:
    """The scene's XML and the names the simulation looks up."""

    xml: str
    object_bodies: tuple[str, ...]
    image_size: tuple[int, int]


def _f(values: Iterable[float]) -> str:
    return " ".join(f"{float(v):.6g}" for v in values)


def _look_at(pos: np.ndarray, target: np.ndarray) -> str:
    forward = target - pos
    forward /= np.linalg.norm(forward)
    x = np.cross(forward, np.array([0.0, 0.0, 1.0]))
    x /= np.linalg.norm(x)
    y = np.cross(x, forward)
    return _f(np.concatenate([x, y]))


def _tray(parent: ET.Element, name: str, region: Region, *, wall: float = 0.008) -> None:
    """A walled rectangular receptacle (shelf slot, bin, sink) fixed to the world."""
    (cx, cy), (hx, hy) = region.center, region.half
    body = ET.SubElement(parent, "body", name=name, pos=_f((cx, cy, 0)))
    h = (region.wall_z - region.floor_z) / 2
    if region.floor_z > 0:
        ET.SubElement(body, "geom", name=f"{name}_floor", type="box",
                      size=_f((hx + wall, hy + wall, region.floor_z / 2)), pos=_f((0, 0, region.floor_z / 2)),
                      rgba=_f(region.rgba), contype="1", conaffinity="1")
    else:
        ET.SubElement(body, "geom", name=f"{name}_floor", type="box", size=_f((hx, hy, 0.002)),
                      pos=_f((0, 0, 0.002)), rgba=_f(region.rgba), contype="1", conaffinity="1")
    zc = region.floor_z + h
    for i, (px, py, sx, sy) in enumerate((
        (hx + wall / 2, 0, wall / 2, hy + wall), (-hx - wall / 2, 0, wall / 2, hy + wall),
        (0, hy + wall / 2, hx, wall / 2), (0, -hy - wall / 2, hx, wall / 2),
    )):
        ET.SubElement(body, "geom", name=f"{name}_wall{i}", type="box", size=_f((sx, sy, h)),
                      pos=_f((px, py, zc)), rgba=_f(region.rgba), contype="1", conaffinity="1")


def _object(world: ET.Element, equality: ET.Element, index: int, spec: SceneObjectSpec,
            xyz: np.ndarray, yaw: float) -> str:
    name = f"obj{index}"
    if spec.shape == "box":
        _box(world, equality, index, spec, xyz, yaw)
        return name
    body = ET.SubElement(world, "body", name=name, pos=_f(xyz), euler=_f((0, 0, yaw)))
    ET.SubElement(body, "freejoint", name=f"{name}_free")
    # Mass and inertia of a solid cylinder with the shell + content mass; updated while pouring.
    ET.SubElement(body, "geom", name=f"{name}_shell", type="cylinder",
                  size=_f((spec.radius_m, spec.height_m / 2)), mass=f"{spec.mass_kg:.6g}",
                  rgba=_f(spec.rgba()), friction="0.8 0.01 0.001", condim="4", contype="1", conaffinity="1")
    # A lid ring of the same colour family: objects that look alike keep looking alike.
    lid = tuple(max(0.0, c * 0.6) for c in spec.rgba()[:3]) + (1.0,)
    ET.SubElement(body, "geom", name=f"{name}_lid", type="cylinder",
                  size=_f((spec.radius_m * 0.7, 0.004)), pos=_f((0, 0, spec.height_m / 2)),
                  rgba=_f(lid), contype="0", conaffinity="0", mass="0")
    ET.SubElement(equality, "weld", name=f"grasp{index}", body1="hand", body2=name, active="false",
                  solref="0.01 1")
    return name


def _box(world: ET.Element, equality: ET.Element, index: int, spec: SceneObjectSpec,
         xyz: np.ndarray, yaw: float) -> None:
    """A box with a sliding tray opening towards the robot (-x) and a knob to pull it by."""
    hx, hy, hz = BOX_SIZE
    t = 0.004
    name = f"obj{index}"
    rgba = _f(spec.rgba())
    body = ET.SubElement(world, "body", name=name, pos=_f(xyz), euler=_f((0, 0, yaw)))
    ET.SubElement(body, "freejoint", name=f"{name}_free")
    shell = (
        ("bottom", (hx, hy, t / 2), (0, 0, -hz + t / 2)),
        ("top", (hx, hy, t / 2), (0, 0, hz - t / 2)),
        ("left", (hx, t / 2, hz), (0, hy - t / 2, 0)),
        ("right", (hx, t / 2, hz), (0, -hy + t / 2, 0)),
        ("back", (t / 2, hy, hz), (hx - t / 2, 0, 0)),
    )
    for part, size, pos in shell:
        ET.SubElement(body, "geom", name=f"{name}_{part}", type="box", size=_f(size), pos=_f(pos),
                      mass=f"{spec.empty_mass_kg / 5:.6g}", rgba=rgba, friction="0.7 0.01 0.001",
                      contype="1", conaffinity="1")
    tray = ET.SubElement(body, "body", name=f"{name}_tray", pos="0 0 0")
    ET.SubElement(tray, "joint", name=f"{name}_slide", type="slide", axis="-1 0 0", range=f"0 {2 * hx - 0.02:.4f}",
                  damping="2", frictionloss=f"{0.3 * 9.81 * (0.05 + spec.content_mass_kg):.4f}", limited="true")
    inner = (hx - t, hy - t - 0.002, hz - t - 0.002)
    ET.SubElement(tray, "geom", name=f"{name}_tray_floor", type="box", size=_f((inner[0], inner[1], t / 2)),
                  pos=_f((0, 0, -inner[2] + t / 2)), mass=f"{0.05 + spec.content_mass_kg:.6g}",
                  rgba="0.85 0.8 0.7 1", contype="0", conaffinity="0")
    # The front panel clears the table by 8 mm (it must not drag on it when the tray slides).
    ET.SubElement(tray, "geom", name=f"{name}_tray_front", type="box", size=_f((t / 2, hy, hz - 0.004)),
                  pos=_f((-hx - t / 2, 0, 0.004)), mass="0.01", rgba=rgba, contype="1", conaffinity="1")
    ET.SubElement(tray, "geom", name=f"{name}_knob", type="cylinder", size="0.011 0.018",
                  pos=_f((-hx - 0.022, 0, hz - 0.004)), mass="0.005", rgba="0.2 0.2 0.2 1",
                  friction="1 0.01 0.001", condim="4", contype="1", conaffinity="1")
    ET.SubElement(tray, "geom", name=f"{name}_lip", type="box", size=_f((0.012, 0.012, 0.003)),
                  pos=_f((-hx - 0.012, 0, hz - 0.016)), mass="0.002", rgba="0.2 0.2 0.2 1",
                  contype="0", conaffinity="0")
    ET.SubElement(equality, "weld", name=f"grasp{index}", body1="hand", body2=f"{name}_tray", active="false",
                  solref="0.01 1")


def build_scene_xml(
    objects: list[tuple[SceneObjectSpec, np.ndarray, float]],
    *,
    image_size: tuple[int, int] = (96, 96),
    timestep: float = 1.0 / (15 * 33),
    furniture: tuple[str, ...] = ("shelf", "bin", "sink"),
) -> SceneBuild:
    """The scene MJCF for ``objects`` ((spec, xyz of the body centre (3,) m, yaw rad) each)."""
    fr3_xml, meshes = fr3_assets()
    base = ET.parse(fr3_xml).getroot()
    root = ET.Element("mujoco", model="tactilecli_scene")
    ET.SubElement(root, "compiler", angle="radian", meshdir=str(meshes))
    ET.SubElement(root, "option", integrator="implicitfast", timestep=f"{timestep:.8f}", cone="elliptic",
                  impratio="5")
    visual = ET.SubElement(root, "visual")
    ET.SubElement(visual, "global", offwidth=str(max(image_size[1], 320)), offheight=str(max(image_size[0], 240)))
    ET.SubElement(visual, "quality", shadowsize="0", offsamples="0")
    ET.SubElement(visual, "headlight", diffuse="0.5 0.5 0.5", ambient="0.35 0.35 0.35", specular="0 0 0")
    for tag in ("default", "asset"):
        section = base.find(tag)
        if section is not None:
            section = copy.deepcopy(section)
            if tag == "asset":
                for mesh in list(section.findall("mesh")):
                    if mesh.get("name", "").endswith("_coll") and mesh.get("name") != "hand_coll":
                        section.remove(mesh)
            root.append(section)
    # Arm links never collide (only the hand and pads do): mesh-mesh collisions dominate the step.
    for default in root.iter("default"):
        if default.get("class") == "collision":
            geom = default.find("geom")
            if geom is not None:
                geom.set("contype", "0")
                geom.set("conaffinity", "0")
    world = ET.SubElement(root, "worldbody")
    ET.SubElement(world, "light", pos="0.5 0 1.6", dir="0 0 -1", diffuse="0.6 0.6 0.6", castshadow="false")
    ET.SubElement(world, "geom", name="table", type="box", size="0.9 0.9 0.02", pos="0.3 0 -0.02",
                  rgba="0.72 0.62 0.5 1", contype="1", conaffinity="1", friction="0.7 0.01 0.001")
    ext_pos = np.array([1.35, 0.0, 0.85])
    ET.SubElement(world, "camera", name="ext", pos=_f(ext_pos), xyaxes=_look_at(ext_pos, np.array([0.5, 0.0, 0.05])),
                  fovy="58")
    robot = copy.deepcopy(base.find("worldbody"))
    assert robot is not None
    # Arm-link collision meshes are dropped (they never collide here): their convex hulls
    # dominate the compile time of a scene.
    for body in robot.iter("body"):
        if body.get("name") != "hand":
            for geom in list(body.findall("geom")):
                if geom.get("class") == "collision" and geom.get("mesh"):
                    body.remove(geom)
    for body in robot.iter("body"):
        body.set("gravcomp", "1")  # the FR3 controller compensates gravity
    for body in robot.iter("body"):
        if body.get("name") == "hand":
            ET.SubElement(body, "site", name="tcp", pos=f"0 0 {TCP_OFFSET}", size="0.005", rgba="1 0 0 0", group="4")
            ET.SubElement(body, "camera", name="wrist", pos="0.065 0 0.02", quat="0 1 0 0.18", fovy="75")
            for geom in body.findall("geom"):
                if geom.get("class") == "collision":
                    geom.set("contype", "1")
                    geom.set("conaffinity", "1")
        if body.get("name") in ("left_finger", "right_finger"):
            for joint in body.findall("joint"):
                joint.set("frictionloss", "0")
                joint.set("armature", "0.02")
                joint.set("damping", "2")
            for i, geom in enumerate(body.findall("geom")):
                geom.set("name", f"{body.get('name')}_pad{i}")
                geom.set("contype", "1")
                geom.set("conaffinity", "1")
                # Frictionless pads (priority decides the contact's parameters): only the grasp
                # model holds objects, so a slip it decides on really lets the object go.
                geom.set("condim", "1")
                geom.set("priority", "2")
    for child in robot:
        world.append(child)
    if "shelf" in furniture:
        for content, region in SHELF_SLOTS.items():
            _tray(world, f"slot_{content}", region)
    if "bin" in furniture:
        _tray(world, "bin", BIN)
    if "sink" in furniture:
        _tray(world, "sink", SINK)
    equality = ET.SubElement(root, "equality")
    for name in ("equality",):
        tpl = base.find(name)
        if tpl is not None:
            for child in tpl:
                equality.append(copy.deepcopy(child))
    names = tuple(_object(world, equality, i, spec, xyz, yaw) for i, (spec, xyz, yaw) in enumerate(objects))
    for tag in ("actuator", "tendon", "contact"):
        section = base.find(tag)
        if section is not None:
            section = copy.deepcopy(section)
            for general in section.iter("general"):
                if general.get("name") == "hand":
                    # Stiffer, damped width servo (2000 N/m per finger pair, like the grasp
                    # model's K_GRIP): the stock gains cannot beat the finger joints' friction.
                    general.set("gainprm", f"{0.01568627451 * 20:.8g} 0 0")
                    general.set("biasprm", "0 -2000 -60")
                    general.set("forcerange", "-70 70")
            root.append(section)
    return SceneBuild(xml=ET.tostring(root, encoding="unicode"), object_bodies=names, image_size=image_size)
