"""franky-sim embedded in this process: a MuJoCo FR3 speaking the libfranka protocol on loopback.

The same server ``franky-sim -s mujoco`` runs from the shell, started in a background thread so
that tests and dry runs need no second process::

    with EmbeddedFrankySim() as sim:          # picks a free 127.x.y.z address
        robot = FrankyRobot(sim.host)
        robot.connect()

What franky-sim provides and what it does not (see docs/hardware.md): joint positions,
velocities and torques from MuJoCo at 1 kHz, the Franka Hand's width, libfranka's motion
generators and error recovery; ``O_F_ext_hat_K`` is always zero (no external wrench) and no
sound exists. :class:`tactilecli.drivers.franky.world.WorldAugmentedRobot` adds both.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from types import TracebackType
from typing import Any

from tactilecli.errors import DriverError

__all__ = ["EmbeddedFrankySim", "loopback_candidates"]


def loopback_candidates(seed: int | None = None) -> Iterator[str]:
    """Loopback addresses 127.a.b.c to try, starting from one derived from the process id.

    Each franky-sim server needs its own address (the FCI port 1337 is fixed), so parallel
    test workers start from different addresses.
    """
    base = (os.getpid() if seed is None else seed) % (200 * 250)
    for k in range(2000):
        n = (base + k) % (200 * 250)
        yield f"127.{50 + n // 250}.{n % 250 + 1}.1"


class EmbeddedFrankySim:
    """Start franky-sim's MuJoCo backend and its server loop in a daemon thread.

    ``host``: a fixed loopback address, or None to pick a free one. ``realtime``: the server
    loop's pace (1.0 = 1 kHz wall clock, as the real robot). Raises DriverError when the
    simulator cannot start (missing MuJoCo, no free address).
    """

    def __init__(self, host: str | None = None, *, realtime: float = 1.0) -> None:
        self._requested = host
        self._realtime = realtime
        self.host = ""
        self._sim: Any = None
        self._server: Any = None

    def start(self) -> EmbeddedFrankySim:
        try:
            import franky_sim
            from franky_sim.mujoco_simulator import MujocoSimulator
        except Exception as exc:
            raise DriverError(f"franky-sim: cannot import its MuJoCo backend ({type(exc).__name__}: {exc})") from exc
        try:
            sim = MujocoSimulator(enable_visualization=False)
            sim.init()
            sim.add_robot()
        except Exception as exc:
            raise DriverError(f"franky-sim: MuJoCo simulator failed to start ({type(exc).__name__}: {exc})") from exc
        candidates = [self._requested] if self._requested else loopback_candidates()
        try:
            server = franky_sim.SimulationServer(sim, hostname_candidates=candidates)
            server.init()
        except OSError as exc:
            sim.cleanup()
            raise DriverError(f"franky-sim: cannot bind the FCI port 1337 on loopback ({exc})") from exc
        server.run_async(self._realtime)
        self._sim, self._server = sim, server
        self.host = server.robot_servers[0].hostname
        return self

    @property
    def mujoco(self) -> tuple[Any, Any]:
        """The running simulator's ``(MjModel, MjData)``."""
        return self._sim.model, self._sim.data

    def stop(self) -> None:
        if self._server is not None:
            self._server.cleanup()
            self._server = None
        if self._sim is not None:
            try:
                self._sim.cleanup()
            except RuntimeError:
                pass
            self._sim = None

    def __enter__(self) -> EmbeddedFrankySim:
        return self.start()

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None) -> None:
        self.stop()

    def __del__(self) -> None:  # pragma: no cover - best effort
        try:
            self.stop()
        except Exception:
            pass
