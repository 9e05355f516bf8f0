"""Regenerate the spectrograms of docs/world.md: one PNG per object, one panel per EP.

    .venv/bin/python docs/img/world/make_spectrograms.py
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from scipy.signal import spectrogram  # noqa: E402

from tactilecli.drivers.trials import capture_trial  # noqa: E402
from tactilecli.recording import read_recording  # noqa: E402
from tactilecli.world.objects import parse_spec  # noqa: E402

OBJECTS = ("jar-01:empty-empty", "can-01:granular-half", "bottle-01:liquid-half", "tub-01:solid-full")
HERE = Path(__file__).resolve().parent


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        for name in OBJECTS:
            obj = parse_spec(name)
            rec = read_recording(capture_trial(obj, Path(tmp) / "t.mcap", seed=5, preset="small"))
            a = rec.audio
            x = a.samples[:, 0].astype(np.float64) / 32768.0
            t0 = int(a.stamps_ns[0])
            spans = [(e.ep, e.t_ns) for e in rec.events if e.kind == "begin"]
            ends = [e.t_ns for e in rec.events if e.kind == "end"]
            fig, axes = plt.subplots(1, 6, figsize=(12, 2.6), sharey=True)
            for ax, (ep, b), e in zip(axes, spans, ends):
                i0 = int((b - t0) * a.sample_rate // 1e9)
                i1 = int((e - t0) * a.sample_rate // 1e9) + a.sample_rate // 4
                f, t, s = spectrogram(x[i0:i1], fs=a.sample_rate, nperseg=1024, noverlap=768)
                ax.pcolormesh(t, f / 1000, 10 * np.log10(s + 1e-12), vmin=-120, vmax=-40, shading="auto",
                              cmap="magma", rasterized=True)
                ax.set_title(ep, fontsize=9)
                ax.set_ylim(0, 12)
                ax.set_xlabel("s", fontsize=8)
                ax.tick_params(labelsize=7)
            axes[0].set_ylabel("kHz", fontsize=8)
            fig.suptitle(f"{name}  ({obj.material}, {obj.rigidity}, {obj.content_substance}, "
                         f"{obj.total_mass_kg * 1000:.0f} g) - fingertip mic 1", fontsize=9)
            fig.tight_layout()
            out = HERE / f"{name.replace(':', '_')}.png"
            fig.savefig(out, dpi=60)
            plt.close(fig)
            print(out, out.stat().st_size)


if __name__ == "__main__":
    main()
