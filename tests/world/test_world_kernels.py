"""The world's compiled audio kernels against its numpy/scipy path: the same samples bit for bit."""

from __future__ import annotations

import numpy as np
import pytest

from tactilecli.drivers.schedule import make_schedule
from tactilecli.drivers.sim import make_sim_driver
from tactilecli.world import audio
from tactilecli.world.objects import parse_spec


class _Null:
    def joint_state(self, *a: object) -> None:
        pass

    def wrench(self, *a: object) -> None:
        pass

    def twist(self, *a: object) -> None:
        pass


def _run(spec: str, seed: int) -> np.ndarray:
    """The audio of a few EPs of ``spec`` (every block still pending: nothing read it)."""
    robot, _ = make_sim_driver(parse_spec(spec), seed=seed)
    robot.connect()
    for proc in make_schedule(seed, eps="swing,tap_table,squeeze,slide", options="small"):
        robot.execute(proc, _Null())
    return robot._w.audio_pending


@pytest.mark.parametrize("spec", ["jar-01:liquid-half", "jar-01,content=granular,fill=half", "jar-01,content=solid,fill=half"])
def test_compiled_kernels_give_the_numpy_samples(spec: str, monkeypatch: pytest.MonkeyPatch) -> None:
    pytest.importorskip("numba")
    monkeypatch.delenv("TACTILECLI_NO_NUMBA", raising=False)
    assert audio._kernels() is not None
    compiled = _run(spec, 4)
    monkeypatch.setenv("TACTILECLI_NO_NUMBA", "1")
    assert audio._kernels() is None
    plain = _run(spec, 4)
    assert compiled.shape == plain.shape and compiled.shape[0] > 44100
    assert np.count_nonzero(compiled) > compiled.size // 2
    assert np.array_equal(compiled, plain)
