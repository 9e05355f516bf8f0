"""The built wheel carries its schemas: build it, install it (no dependencies) into a fresh venv,
and validate from there, in a subprocess whose sys.path holds neither the checkout nor its
editable install. The dependencies (jsonschema, numpy, pandas...) come from the project's venv
through one .pth line naming its site-packages (a plain path line: that folder's own .pth files,
the editable finder among them, are not run)."""

from __future__ import annotations

import importlib.util
import os
import shutil
import subprocess
import sys
import sysconfig
import textwrap
import venv
from pathlib import Path

import pytest

from tests.conftest import require_system

REPO = Path(__file__).resolve().parents[2]

CHECK = textwrap.dedent('''
    import json, shutil, sys
    from pathlib import Path

    import numpy as np
    import pandas as pd

    import tactilecli
    venv_dir, repo = Path(sys.argv[1]).resolve(), Path(sys.argv[2]).resolve()
    where = Path(tactilecli.__file__).resolve()
    assert where.is_relative_to(venv_dir), f"tactilecli imported from {where}, not the wheel in {venv_dir}"
    assert not any(Path(p or ".").resolve() == repo for p in sys.path), sys.path

    from tactilecli.dataset import open_dataset, read_manifest, write_store
    from tactilecli.errors import DatasetError
    from tactilecli.recording.metadata import METADATA_SCHEMA
    from tactilecli.recording.msgdefs import EP_EVENT_MSG
    from tactilecli.recording.topicmap import TOPIC_MAP_SCHEMA
    from tactilecli.schemas import SCHEMA_NAMES, load_schema, msg_definition, resource

    for name in SCHEMA_NAMES:
        assert load_schema(name)["$schema"].startswith("https://json-schema.org/")
    assert load_schema("recording-metadata") == METADATA_SCHEMA
    assert load_schema("topic-map") == TOPIC_MAP_SCHEMA
    assert msg_definition("tactilecli_msgs/msg/EpEvent") == EP_EVENT_MSG
    assert resource("tactilecli_msgs/package.xml").is_file()

    trials = pd.DataFrame([{"trial_id": "t0", "split": "train", "source": "t0.mcap", "sha256": "0" * 64,
                            "object_id": "o", "content": "empty", "fill": "empty", "material": "metal",
                            "rigidity": "rigid", "duration_s": 1.0, "n_windows": 2, "first_window": 0}])
    windows = pd.DataFrame([{"trial_id": "t0", "window_index": w, "start_s": 0.25 * w, "end_s": 0.25 * w + 0.5,
                             "ep": "shake", "ep_index": 0, "valid": True} for w in range(2)])
    arrays = {"mel": np.zeros((2, 1, 64, 69), np.float32), "wrench": np.zeros((2, 50, 6), np.float32),
              "velocity": np.zeros((2, 50, 3), np.float32)}
    stats = {"mel": {"mean": 0.0, "std": 1.0}, "wrench": {"mean": [0.0] * 6, "std": [1.0] * 6},
             "velocity": {"mean": [0.0] * 3, "std": [1.0] * 3}}
    ds = write_store("ds", trials=trials, windows=windows, arrays=arrays, stats=stats)
    assert len(open_dataset(ds)) == 2

    # a bad manifest is rejected by the packaged schema
    manifest = json.loads((ds / "manifest.json").read_text())
    manifest["n_windows"] = "two"
    (ds / "manifest.json").write_text(json.dumps(manifest))
    try:
        read_manifest(ds)
    except DatasetError as exc:
        assert "manifest field n_windows" in str(exc), exc
    else:
        raise AssertionError("a manifest with n_windows 'two' was accepted")

    # an installation without the schema refuses to write or read a store (no silent skip)
    Path(str(resource("dataset-manifest.schema.json"))).unlink()
    for call in (lambda: read_manifest(ds), lambda: write_store("ds2", trials=trials, windows=windows,
                                                                 arrays=arrays, stats=stats)):
        try:
            call()
        except DatasetError as exc:
            assert "dataset-manifest.schema.json: not found in the installed tactilecli package" in str(exc), exc
        else:
            raise AssertionError("no error without the packaged manifest schema")
    print("ok", where)
''')


def _run(cmd: list[str], **kw: object) -> subprocess.CompletedProcess[str]:
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=300, check=False, **kw)  # type: ignore[call-overload]
    assert res.returncode == 0, f"{' '.join(cmd)}\n{res.stdout[-3000:]}\n{res.stderr[-3000:]}"
    return res


@pytest.mark.slow
def test_the_installed_wheel_validates_with_its_packaged_schemas(tmp_path: Path) -> None:
    require_system("setuptools in the project's venv (the build backend, used with --no-build-isolation)",
                   importlib.util.find_spec("setuptools") is not None, "pip install setuptools")
    require_system("pip in the project's venv", importlib.util.find_spec("pip") is not None, "python -m ensurepip")
    # Build from a copy of the sources, so the checkout gets no build/ or egg-info from this test.
    src = tmp_path / "src"
    src.mkdir()
    for name in ("pyproject.toml", "README.md"):
        shutil.copy2(REPO / name, src / name)
    shutil.copytree(REPO / "tactilecli", src / "tactilecli", ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
    env = {k: v for k, v in os.environ.items() if not k.startswith("PYTHON")}
    _run([sys.executable, "-m", "pip", "wheel", str(src), "--no-deps", "--no-build-isolation", "--no-index",
          "--quiet", "-w", str(tmp_path / "wheel")], cwd=tmp_path, env=env)
    (wheel,) = (tmp_path / "wheel").glob("tactilecli-*.whl")

    target = tmp_path / "venv"
    venv.EnvBuilder(with_pip=False, clear=True, symlinks=os.name != "nt").create(target)
    python = target / "bin" / "python"
    _run([sys.executable, "-m", "pip", "--python", str(python), "install", "--no-deps", "--no-index", "--quiet",
          str(wheel)], cwd=tmp_path, env=env)
    site = Path(_run([str(python), "-c", "import sysconfig; print(sysconfig.get_path('purelib'))"],
                     cwd=tmp_path, env=env).stdout.strip())
    deps = Path(sysconfig.get_path("purelib")).resolve()
    assert deps != REPO and not (deps / "tactilecli").exists(), deps
    (site / "_tactilecli_test_deps.pth").write_text(f"{deps}\n")

    work = tmp_path / "work"
    work.mkdir()
    res = _run([str(python), "-I", "-c", CHECK, str(target), str(REPO)], cwd=work, env=env)
    assert res.stdout.startswith("ok "), res.stdout
