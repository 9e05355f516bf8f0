"""franky-sim plus the synthetic world: a complete simulated trial through the real driver.

franky-sim simulates the arm (joints, gripper) but no object: its external wrench is zero and
nothing makes a sound. :class:`WorldAugmentedRobot` wraps a :class:`FrankyRobot`, collects the
arm's *measured* 1 kHz end-effector motion (``O_T_EE`` and the gripper width) during each
procedure, runs the world's streaming :class:`~tactilecli.world.sensors.SensorModel` on it, and
publishes the measured wrench plus the object's wrench, with the object's contact sound going
to its :class:`WorldMicrophone`. Joint states and the end-effector velocity stay franky-sim's.

The model starts at the first ``grasp`` transit (the object stands on the table there, which
fixes the table height); before it the object plays no part and the microphones hear silence.
Each procedure's messages are published after the procedure finished, in time order.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from tactilecli.drivers.audio_devices import BLOCK
from tactilecli.drivers.base import AudioBlock, Procedure, StateSink
from tactilecli.drivers.franky.robot import FrankyRobot
from tactilecli.errors import ConfigError
from tactilecli.labels import TRANSIT

__all__ = ["WorldAugmentedRobot", "WorldMicrophone", "world_object"]


def world_object(config: Mapping[str, Any]) -> tuple[Any, int]:
    """The world's object and seed from a driver configuration.

    ``"world": true`` takes the capture's own object (``object``, an ObjectSpec dict the driver
    registry adds from ``--object``) and ``seed``; ``"world": {"object": {object_id, material,
    rigidity, content, fill}, "seed": 0}`` names one directly.
    """
    from tactilecli.world.objects import ObjectSpec, make_object

    world = config.get("world")
    seed = config.get("seed", 0)
    if world is True:
        spec = config.get("object")
        if not isinstance(spec, Mapping):
            raise ConfigError("world: true needs the capture's --object (the driver config has no 'object')")
        try:
            return ObjectSpec.from_dict(dict(spec)), int(seed)
        except (KeyError, TypeError, ValueError) as exc:
            raise ConfigError(f"object: {spec!r} is not an object spec ({exc})") from exc
    if not isinstance(world, Mapping):
        raise ConfigError(f"world: {world!r} (expected true or a mapping with 'object' and 'seed')")
    obj = world.get("object")
    need = ("object_id", "material", "rigidity", "content", "fill")
    if not isinstance(obj, Mapping) or any(k not in obj for k in need):
        raise ConfigError(f"world.object: {obj!r} (expected a mapping with {', '.join(need)})")
    seed = world.get("seed", seed)
    if isinstance(seed, bool) or not isinstance(seed, int):
        raise ConfigError(f"world.seed: {seed!r} (expected an integer)")
    return make_object(str(obj["object_id"]), str(obj["material"]), str(obj["rigidity"]), str(obj["content"]),
                       str(obj["fill"]), seed=seed), seed


class WorldMicrophone:
    """The world's fingertip microphones: audio blocks the augmented robot pushes, on its clock."""

    def __init__(self, channels: int = 2, sample_rate: int = 44100) -> None:
        self.channels = channels
        self.sample_rate = sample_rate
        self._t0_ns: int | None = None
        self._samples: list[np.ndarray] = []
        self._have = 0  # samples pushed (from t0)
        self._sent = 0  # samples returned in blocks

    def start(self, clock_ns: int) -> None:
        self._t0_ns = clock_ns

    def push(self, t_first_ns: int, audio: np.ndarray, *, upto_ns: int | None = None) -> None:
        """Append world audio whose first sample is at ``t_first_ns`` (silence fills any gap)."""
        if self._t0_ns is None:
            return
        k = round((t_first_ns - self._t0_ns) * self.sample_rate / 1e9)
        if k > self._have:
            self._samples.append(np.zeros((k - self._have, self.channels), dtype=np.int16))
            self._have = k
        skip = max(0, self._have - k)
        if skip < audio.shape[0]:
            self._samples.append(np.asarray(audio[skip:], dtype=np.int16))
            self._have += audio.shape[0] - skip
        if upto_ns is not None:
            self.pad_to(upto_ns)

    def pad_to(self, t_ns: int) -> None:
        """Silence up to ``t_ns`` (no object yet)."""
        if self._t0_ns is None:
            return
        k = round((t_ns - self._t0_ns) * self.sample_rate / 1e9)
        if k > self._have:
            self._samples.append(np.zeros((k - self._have, self.channels), dtype=np.int16))
            self._have = k

    def read(self, until_ns: int | None = None) -> list[AudioBlock]:
        if self._t0_ns is None:
            return []
        limit = self._have
        if until_ns is not None:
            limit = min(limit, round((until_ns - self._t0_ns) * self.sample_rate / 1e9))
        n_blocks = (limit - self._sent) // BLOCK
        if n_blocks <= 0:
            return []
        data = np.concatenate(self._samples) if len(self._samples) > 1 else self._samples[0]
        out = []
        for _ in range(n_blocks):
            i0 = self._sent - (self._have - data.shape[0])
            out.append(AudioBlock(t_ns=self._t0_ns + round(self._sent * 1e9 / self.sample_rate),
                                  samples=data[i0 : i0 + BLOCK].copy()))
            self._sent += BLOCK
        keep = self._have - self._sent
        self._samples = [data[data.shape[0] - keep :]] if keep else []
        return out

    def stop(self) -> list[AudioBlock]:
        return self.read()

    def facts(self) -> Mapping[str, str]:
        return {"driver": "world", "device": "synthetic world fingertip microphones", "clock_offset_ns": "0",
                "channels": str(self.channels), "sample_rate": str(self.sample_rate)}


class _Buffer:
    """A sink that keeps one procedure's messages."""

    def __init__(self) -> None:
        self.joints: list[tuple[int, Sequence[str], Sequence[float], Sequence[float], Sequence[float]]] = []
        self.wrenches: dict[int, tuple[Sequence[float], Sequence[float]]] = {}
        self.twists: dict[int, tuple[Sequence[float], Sequence[float]]] = {}

    def joint_state(self, t_ns: int, names: Sequence[str], position: Sequence[float], velocity: Sequence[float],
                    effort: Sequence[float]) -> None:
        self.joints.append((t_ns, names, position, velocity, effort))

    def wrench(self, t_ns: int, force: Sequence[float], torque: Sequence[float]) -> None:
        self.wrenches[t_ns] = (force, torque)

    def twist(self, t_ns: int, linear: Sequence[float], angular: Sequence[float]) -> None:
        self.twists[t_ns] = (linear, angular)


class WorldAugmentedRobot:
    """A :class:`FrankyRobot` on franky-sim whose held object comes from the synthetic world."""

    name = "franky+world"

    def __init__(self, inner: FrankyRobot, obj: Any, *, seed: int = 0, microphone: WorldMicrophone | None = None) -> None:
        self.inner = inner
        self.obj = obj
        self.seed = seed
        self.microphone = microphone or WorldMicrophone()
        self._model: Any = None
        self._states: list[tuple[int, np.ndarray, np.ndarray, float]] = []
        self._last_ms: int | None = None
        inner.on_state = self._collect

    # -- protocol -----------------------------------------------------------------------------

    def connect(self) -> None:
        self.inner.connect()

    def clock_ns(self) -> int:
        return self.inner.clock_ns()

    def check(self, procedure: Procedure) -> None:
        self.inner.check(procedure)

    def executed_params(self, procedure: Procedure) -> Mapping[str, Any] | None:
        return self.inner.executed_params(procedure)

    def stop(self) -> None:
        self.inner.stop()

    def close(self) -> None:
        self.inner.close()

    def facts(self) -> Mapping[str, str]:
        facts = dict(self.inner.facts())
        facts["driver"] = "franky+world"
        facts["world_object_id"] = str(self.obj.object_id)
        facts["world_seed"] = str(self.seed)
        facts["world_provides"] = "object wrench (added to O_F_ext_hat_K) and fingertip audio"
        return facts

    def execute(self, procedure: Procedure, sink: StateSink) -> None:
        buf = _Buffer()
        self._states = []
        try:
            self.inner.execute(procedure, buf)
        finally:
            self._flush(procedure, buf, sink)

    # -- world --------------------------------------------------------------------------------

    def _collect(self, t_ns: int, state: Any) -> None:
        pose = state.O_T_EE
        self._states.append((t_ns, np.asarray(pose.translation, dtype=np.float64),
                             np.asarray(pose.matrix, dtype=np.float64)[:3, :3], self.inner._gripper_width()))

    def _flush(self, procedure: Procedure, buf: _Buffer, sink: StateSink) -> None:
        from tactilecli.world.sensors import SensorModel

        states = self._states
        world = None
        if self._model is None and procedure.ep == TRANSIT and procedure.params.get("motion") == "grasp" and states:
            p0 = states[0][1]
            self._model = SensorModel(self.obj, n_mics=self.microphone.channels,
                                      sample_rate=self.microphone.sample_rate, seed=self.seed,
                                      table_xy=(float(p0[0]), float(p0[1])))
        if self._model is not None and len(states) >= 2:
            t = np.array([s[0] for s in states], dtype=np.int64)
            start = t[0] if self._last_ms is None else self._last_ms + 1_000_000
            grid = np.arange(start, t[-1] + 1, 1_000_000, dtype=np.int64)
            if grid.size:
                from tactilecli.world.sensors import Motion

                tcp = np.stack([np.interp(grid, t, np.array([s[1][i] for s in states])) for i in range(3)], axis=1)
                near = np.clip(np.searchsorted(t, grid), 0, len(t) - 1)
                rot = np.stack([states[k][2] for k in near])
                width = np.interp(grid, t, np.array([s[3] for s in states]))
                ep = procedure.ep if procedure.ep != TRANSIT else "transit"
                world = self._model.step(Motion(int(grid[0]), tcp, rot, width), ep)
                self._last_ms = int(grid[-1])
                self.microphone.push(int(world.audio_t0_ns), world.audio)
        if world is None and buf.joints:
            self.microphone.pad_to(buf.joints[-1][0])
        # publish in time order: measured wrench + the object's wrench (interpolated to the stamp)
        wl, tw = buf.wrenches, buf.twists
        for t_ns, names, pos, vel, eff in buf.joints:
            sink.joint_state(t_ns, names, pos, vel, eff)
            f, tq = wl.get(t_ns, ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0)))
            w = np.concatenate([np.asarray(f, dtype=np.float64), np.asarray(tq, dtype=np.float64)])
            if world is not None and world.stamps_ns.size:
                w = w + np.array([np.interp(t_ns, world.stamps_ns, world.wrench[:, i]) for i in range(6)])
            sink.wrench(t_ns, w[:3].tolist(), w[3:].tolist())
            lin, ang = tw.get(t_ns, ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0)))
            sink.twist(t_ns, lin, ang)
