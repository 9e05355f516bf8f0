"""`tactilecli capture`, `tactilecli world catalogue|benchmark|listen`: results and error paths."""

from __future__ import annotations

import json
import wave
from pathlib import Path

import jsonschema
import pytest
from typer.testing import CliRunner

from tactilecli.cli.main import app
from tactilecli.scenes import benchmark as bench_mod
from tactilecli.schemas import load_schema
from tactilecli.world.catalogue import plan_trials

runner = CliRunner()


def test_capture_and_listen(tmp_path: Path) -> None:
    out = tmp_path / "c.mcap"
    r = runner.invoke(app, ["capture", "--object", "can-01:granular-half", "--seed", "3", "--eps", "shake",
                            "--preset", "small", "--out", str(out), "--json"])
    assert r.exit_code == 0, r.output
    doc = json.loads(r.stdout)
    assert doc["path"] == str(out) and doc["eps"] == ["shake"] and out.stat().st_size == doc["bytes"]
    jsonschema.validate(doc["object"], load_schema("object-spec"))
    wav = tmp_path / "c.wav"
    r = runner.invoke(app, ["world", "listen", str(out), "--out", str(wav), "--json"])
    assert r.exit_code == 0, r.output
    with wave.open(str(wav)) as w:
        assert w.getnchannels() == 2 and w.getframerate() == 44100
        assert abs(w.getnframes() / 44100 - json.loads(r.stdout)["duration_s"]) < 1e-3


@pytest.mark.parametrize("args, message", [
    (["capture", "--object", "nope-01", "--out", "{t}/x.mcap"], "no catalogue object 'nope-01'"),
    (["capture", "--out", "{t}/x.mcap"], "--object: required"),
    (["capture", "--object", "jar-01", "--out", "{t}/x.wav"], "expected a .mcap"),
    (["capture", "--object", "jar-01", "--out", "{t}/no/x.mcap"], "does not exist"),
    (["capture", "--object", "jar-01", "--eps", "spin", "--out", "{t}/x.mcap"], "--eps"),
    (["capture", "--object", "jar-01", "--driver", "ur5", "--out", "{t}/x.mcap"], "--driver 'ur5'"),
    (["capture", "--object", "jar-01", "--driver", "franky", "--out", "{t}/x.mcap"], "needs --robot"),
    (["capture", "--object", "jar-01", "--preset", "huge", "--out", "{t}/x.mcap"], "--preset 'huge'"),
    (["world", "benchmark", "--out", "{t}/b", "--preset", "huge"], "--preset 'huge'"),
    (["world", "benchmark", "--out", "{t}/b", "--jobs", "0"], "--jobs '0'"),
])
def test_cli_errors(tmp_path: Path, args: list[str], message: str) -> None:
    r = runner.invoke(app, [a.replace("{t}", str(tmp_path)) for a in args])
    assert r.exit_code == 1, r.output
    assert message in r.output
    assert "Traceback" not in r.output


def test_listen_without_audio(tmp_path: Path) -> None:
    from tactilecli.recording import RecordingWriter

    path = tmp_path / "silent.mcap"
    with RecordingWriter(path) as w:
        w.write_wrench(1_000, force=(0, 0, 1), torque=(0, 0, 0))
    r = runner.invoke(app, ["world", "listen", str(path), "--out", str(tmp_path / "s.wav")])
    assert r.exit_code == 1 and "/tactile/audio" in r.output and "Traceback" not in r.output


def test_catalogue_json() -> None:
    r = runner.invoke(app, ["world", "catalogue", "--json"])
    assert r.exit_code == 0, r.output
    doc = json.loads(r.stdout)
    assert len(doc["containers"]) == 19
    assert sum(o["trials"]["train"] for o in doc["objects"]) == 136
    assert doc["distribution"]["unseen"]["fill"] == {"empty": 12, "half": 9, "full": 6}
    r = runner.invoke(app, ["world", "catalogue"])
    assert r.exit_code == 0 and "jar-01" in r.output


@pytest.mark.slow
def test_benchmark_layout_and_resume(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    full = plan_trials("small")
    subset = [next(p for p in full if p.split == s) for s in ("train", "seen", "unseen")]
    monkeypatch.setattr(bench_mod, "plan_trials", lambda preset, seed=0: subset)
    seen: list[tuple[int, int | None]] = []
    manifest = bench_mod.build_benchmark(tmp_path / "b", preset="small", jobs=2,
                                         on_progress=lambda d, t, s: seen.append((d, t)))
    doc = json.loads(manifest.read_text())
    jsonschema.validate(doc, load_schema("benchmark"))
    assert doc["format"] == "tactilecli-benchmark" and doc["preset"] == "small"
    for split in ("train", "seen", "unseen"):
        (rel,) = doc["splits"][split]
        assert rel.startswith(f"{split}/") and (tmp_path / "b" / rel).stat().st_size > 1_000_000
    assert seen[-1] == (3, 3)
    before = {p: p.stat().st_mtime_ns for p in (tmp_path / "b").rglob("*.mcap")}
    bench_mod.build_benchmark(tmp_path / "b", preset="small", jobs=1)  # resumes: nothing to redo
    assert before == {p: p.stat().st_mtime_ns for p in (tmp_path / "b").rglob("*.mcap")}
    assert not list((tmp_path / "b").rglob("*.partial*"))


def _demo_shaped(path: Path) -> Path:
    """A demonstration episode's topics: joint states and audio from 0 ns, no wrench topic."""
    import numpy as np

    from tactilecli.recording import RecordingWriter

    with RecordingWriter(path) as w:
        w.write_audio_info(44100, 2)
        for k in range(30):
            w.write_joint_state(k * 66_666_667, [f"fr3_joint{i}" for i in range(1, 8)], [0.0] * 7)
        w.write_audio_stream(0, np.ones((44100, 2), np.int16), 44100)
    return path


def test_listen_on_a_demo_episode_needs_no_wrench(tmp_path: Path) -> None:
    demo = _demo_shaped(tmp_path / "pour-seen-s0-e0000.mcap")
    r = runner.invoke(app, ["world", "listen", str(demo), "--out", str(tmp_path / "d.wav"), "--json"])
    assert r.exit_code == 0, r.output
    with wave.open(str(tmp_path / "d.wav")) as w:
        assert w.getnchannels() == 2 and w.getnframes() == 44100
    assert not list(tmp_path.glob(".*partial*"))


def test_listen_to_a_missing_folder_is_one_line(tmp_path: Path) -> None:
    import os
    import subprocess
    import sys

    demo = _demo_shaped(tmp_path / "d.mcap")
    res = subprocess.run([sys.executable, "-m", "tactilecli.cli.main", "world", "listen", str(demo), "--out",
                          "nodir/x.wav"], capture_output=True, text=True, cwd=tmp_path, timeout=120,
                         env={**os.environ, "COLUMNS": "80"})
    assert res.returncode == 1
    assert res.stderr.strip() == "error: --out nodir/x.wav: folder nodir does not exist"
    assert "Exception ignored" not in res.stderr and not (tmp_path / "nodir").exists()


def test_catalogue_fits_80_columns_one_configuration_per_line() -> None:
    import os
    import subprocess
    import sys

    cmd = [sys.executable, "-m", "tactilecli.cli.main", "world", "catalogue"]
    env = {**os.environ, "COLUMNS": "80"}
    lines = subprocess.run(cmd, capture_output=True, text=True, timeout=120, env=env, check=True).stderr.splitlines()
    assert max(len(x) for x in lines) <= 80
    assert lines[0].split() == ["name", "material", "rigidity", "R", "mm", "H", "mm", "g", "train", "seen", "unseen"]
    rows = lines[1:-1]
    assert len(rows) == 78 and all(len(x.split()) == 9 for x in rows)
    assert lines[-1] == "78 configurations; trials (preset paper): train 136, seen 27, unseen 27"
    wide = subprocess.run([*cmd, "--wide"], capture_output=True, text=True, timeout=120, env=env,
                          check=True).stderr.splitlines()
    assert "wall" in wide[0] and "borosilicate" in wide[1] and len(wide) == len(lines)
