"""The report page in a real browser: headless Chromium loads index.html, every image decodes,
and a screenshot is not blank. Skips (with the reason) where Chromium is absent; fails where CI=true."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from tactilecli.report import build_report

from ..conftest import require_system
from ._inputs_factory import write_experiment, write_run

_FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
          "--disable-component-update", "--disable-sync", "--no-first-run", "--disable-extensions",
          "--disable-default-apps", "--mute-audio"]

#: Appended to a copy of the page: after load, record how many images decoded.
_PROBE = """<script>
window.addEventListener('load', function () {
  var imgs = Array.prototype.slice.call(document.images);
  var ok = imgs.filter(function (i) { return i.complete && i.naturalWidth > 0 && i.naturalHeight > 0; }).length;
  document.body.setAttribute('data-images', ok + '/' + imgs.length);
});
</script>"""


def _chromium() -> str | None:
    for name in ("chromium", "chromium-browser", "google-chrome"):
        path = shutil.which(name)
        if path:
            return path
    return "/usr/bin/chromium" if os.access("/usr/bin/chromium", os.X_OK) else None


def _run(browser: str, profile: Path, *args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([browser, *_FLAGS, f"--user-data-dir={profile}", *args],
                          capture_output=True, text=True, timeout=120, check=False)


@pytest.mark.slow
def test_report_loads_in_headless_chromium(tmp_path: Path) -> None:
    browser = _chromium()
    require_system("chromium", browser is not None, "apt-get install -y chromium")
    assert browser is not None
    runs = [write_run(tmp_path / "ours" / f"seed{s}", seed=s, rollouts=(s == 0)) for s in range(2)]
    exp = write_experiment(tmp_path / "exp")
    index = build_report([*runs, exp], tmp_path / "report")
    n_img = index.read_text().count("<img ")
    assert n_img >= 6

    probe = index.with_name("probe.html")
    probe.write_text(index.read_text().replace("</body>", _PROBE + "</body>"))
    dom = _run(browser, tmp_path / "profile1", "--virtual-time-budget=10000", "--dump-dom", probe.as_uri())
    assert dom.returncode == 0, dom.stderr[-2000:]
    m = re.search(r'data-images="(\d+)/(\d+)"', dom.stdout)
    assert m is not None, f"the probe did not run: {dom.stdout[:500]}"
    assert (int(m.group(1)), int(m.group(2))) == (n_img, n_img), "an image did not decode"
    # the probe can tell: a page with one damaged image counts one fewer
    broken = probe.with_name("broken.html")
    broken.write_text(re.sub(r'src="data:image/png;base64,[^"]+"', 'src="data:image/png;base64,iVBORw0KGgoAAAA"',
                             probe.read_text(), count=1))
    dom = _run(browser, tmp_path / "profile3", "--virtual-time-budget=10000", "--dump-dom", broken.as_uri())
    m = re.search(r'data-images="(\d+)/(\d+)"', dom.stdout)
    assert m is not None and (int(m.group(1)), int(m.group(2))) == (n_img - 1, n_img)

    shot = tmp_path / "shot.png"
    res = _run(browser, tmp_path / "profile2", "--window-size=1280,2400", "--hide-scrollbars",
               f"--screenshot={shot}", index.as_uri())
    assert res.returncode == 0 and shot.is_file(), res.stderr[-2000:]
    pixels = np.asarray(Image.open(shot).convert("RGB"), dtype=np.float32)
    assert pixels.shape[0] >= 2000 and pixels.shape[1] >= 1200
    assert pixels.std() > 10, "the screenshot is blank"
    # images are drawn: many distinct colours (bars, matrices), not just text on white
    colours = np.unique(pixels.reshape(-1, 3).astype(np.uint8), axis=0)
    assert len(colours) > 200
