"""Benchmark the task scenes: simulated steps/s, rendered frames/s, time to record a demonstration.

Ours vs the alternative in one run:
- physics: our scene model (arm-link collision meshes dropped, gravity compensation, grasp
  welds) vs the same scene built from franky-sim's stock FR3 (every link's collision mesh on,
  the MuJoCo defaults franky-sim's MujocoSimulator uses);
- rendering: our offscreen settings (no shadows, no multisampling) vs franky-sim's
  (shadowsize 4096, offsamples 8), same scene, same image size;
- one expert demonstration recorded to MCAP (pour: one object; rearrange: three).

Usage: ``MUJOCO_GL=egl python benchmarks/bench_scenes.py [--quick]``; prints one JSON document.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import tempfile
import time
import xml.etree.ElementTree as ET
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from tactilecli.scenes.build import build_scene_xml, fr3_assets  # noqa: E402
from tactilecli.scenes.record import record_episode  # noqa: E402
from tactilecli.scenes.tasks import sample_objects  # noqa: E402


def _stock_variant(xml: str) -> str:
    """The same scene with the FR3's collision meshes back on every link (franky-sim stock)."""
    fr3, _ = fr3_assets()
    stock = ET.parse(fr3).getroot()
    root = ET.fromstring(xml)
    asset = root.find("asset")
    assert asset is not None
    have = {m.get("name") for m in asset.findall("mesh")}
    for mesh in stock.find("asset").findall("mesh"):  # type: ignore[union-attr]
        if mesh.get("name") not in have:
            asset.append(mesh)
    stock_bodies = {b.get("name"): b for b in stock.iter("body")}
    for body in root.iter("body"):
        src = stock_bodies.get(body.get("name"))
        if src is None:
            continue
        for geom in src.findall("geom"):
            if geom.get("class") == "collision" and geom.get("mesh") and body.get("name") != "hand":
                g = ET.SubElement(body, "geom", dict(geom.attrib))
                g.set("contype", "1")
                g.set("conaffinity", "1")
    for default in root.iter("default"):
        if default.get("class") == "collision":
            g = default.find("geom")
            if g is not None:
                g.set("contype", "1")
                g.set("conaffinity", "1")
    return ET.tostring(root, encoding="unicode")


def _steps_per_s(xml: str, n: int) -> float:
    m = mujoco.MjModel.from_xml_string(xml)
    d = mujoco.MjData(m)
    d.qpos[:7] = (0.0, -0.35, 0.0, -2.2, 0.0, 1.85, 0.785)
    d.ctrl[:7] = d.qpos[:7]
    mujoco.mj_forward(m, d)
    for _ in range(50):
        mujoco.mj_step(m, d)
    t = time.perf_counter()
    for k in range(n):
        d.ctrl[0] = 0.3 * np.sin(k * 0.002)
        mujoco.mj_step(m, d)
    return n / (time.perf_counter() - t)


def _frames_per_s(xml: str, size: int, n: int, *, shadows: bool) -> float:
    root = ET.fromstring(xml)
    q = root.find("visual").find("quality")  # type: ignore[union-attr]
    if shadows:
        q.set("shadowsize", "4096")  # type: ignore[union-attr]
        q.set("offsamples", "8")  # type: ignore[union-attr]
        for light in root.iter("light"):
            light.set("castshadow", "true")
    m = mujoco.MjModel.from_xml_string(ET.tostring(root, encoding="unicode"))
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    r = mujoco.Renderer(m, size, size)
    for cam in ("ext", "wrist"):
        r.update_scene(d, camera=cam)
        r.render()
    t = time.perf_counter()
    for k in range(n):
        r.update_scene(d, camera="ext" if k % 2 else "wrist")
        r.render()
    fps = n / (time.perf_counter() - t)
    r.close()
    return fps


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="fewer steps and frames")
    args = ap.parse_args()
    n_steps, n_frames = (1000, 40) if args.quick else (5000, 200)
    objects = sample_objects("rearrange", "seen", np.random.default_rng(0))
    ours = build_scene_xml(objects, image_size=(128, 128)).xml
    stock = _stock_variant(ours)
    t = time.perf_counter()
    mujoco.MjModel.from_xml_string(ours)
    compile_ours = time.perf_counter() - t
    t = time.perf_counter()
    mujoco.MjModel.from_xml_string(stock)
    compile_stock = time.perf_counter() - t
    out: dict[str, object] = {
        "machine": {"cpu": platform.processor() or platform.machine(), "cores": os.cpu_count(),
                    "load_avg_1m": os.getloadavg()[0], "mujoco": mujoco.__version__,
                    "MUJOCO_GL": os.environ.get("MUJOCO_GL")},
        "physics_steps_per_s": {"ours": _steps_per_s(ours, n_steps), "franky_sim_stock_collisions": _steps_per_s(stock, n_steps),
                                "timestep_s": 1 / (15 * 33), "control_step_substeps": 33},
        "compile_s": {"ours": compile_ours, "franky_sim_stock_collisions": compile_stock},
        "render_frames_per_s": {},
        "record_demo_s": {},
    }
    for size in (96, 128):
        out["render_frames_per_s"][f"{size}x{size}"] = {  # type: ignore[index]
            "ours_no_shadows": _frames_per_s(ours, size, n_frames, shadows=False),
            "franky_sim_shadows_msaa8": _frames_per_s(ours, size, n_frames, shadows=True),
        }
    with tempfile.TemporaryDirectory() as tmp:
        for task in (("pour",) if args.quick else ("pour", "rearrange")):
            t = time.perf_counter()
            entry = record_episode(task, Path(tmp), objects="seen", seed=0, episode=0, image_size=(96, 96))
            dt = time.perf_counter() - t
            size_mb = (Path(tmp) / str(entry["path"])).stat().st_size / 1e6
            out["record_demo_s"][task] = {"seconds": dt, "steps": entry["n_steps"],  # type: ignore[index]
                                          "sim_seconds": int(entry["n_steps"]) / 15, "file_mb": size_mb,
                                          "expert_success": entry["overall_success"]}
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
