"""A machine that cannot take the output (disk full, a file size limit, no permission) is one
``error:`` line and exit code 1, not a traceback; a full disk once killed a policy experiment's
rollout with 60 lines of traceback."""

from __future__ import annotations

import errno
import resource
import signal
import subprocess
import sys
from pathlib import Path

from tactilecli.cli._common import environment_error_line

TACTILECLI = Path(sys.executable).with_name("tactilecli")


def _limit_file_size() -> None:
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # a write past the limit fails with EFBIG instead
    resource.setrlimit(resource.RLIMIT_FSIZE, (256 * 1024, 256 * 1024))


def test_a_file_size_limit_is_one_line(tmp_path: Path) -> None:
    out = tmp_path / "demos"
    res = subprocess.run([str(TACTILECLI), "world", "demos", "pour", "--episodes", "1", "--out", str(out),
                          "--no-cameras", "--image-size", "32"], capture_output=True, text=True, timeout=600,
                         preexec_fn=_limit_file_size, env={"COLUMNS": "300", "PATH": "/usr/bin:/bin",
                                                           "MUJOCO_GL": "egl", "OMP_NUM_THREADS": "1"})
    assert res.returncode == 1, res.stderr[-2000:]
    lines = [ln for ln in (res.stdout + res.stderr).splitlines() if ln.startswith("error:")]
    assert len(lines) == 1 and "Traceback" not in res.stderr, res.stderr[-2000:]
    assert "file too large" in lines[0] and "ulimit -f" in lines[0]
    assert not list(out.glob("*.mcap"))  # nothing half-written looks complete


def test_the_line_names_the_file_and_a_remedy() -> None:
    line = environment_error_line(OSError(errno.ENOSPC, "No space left on device", "/data/run/model.safetensors"))
    assert line == ("no space left on device: /data/run/model.safetensors; free some space, then run the "
                    "command again (finished parts are kept)")
    assert environment_error_line(OSError(errno.EROFS, "Read-only file system")).startswith("read-only file system; ")
    assert environment_error_line(FileNotFoundError(errno.ENOENT, "No such file", "x")) is None  # a bug: traceback
