"""The capture session: drive a robot and microphone through a schedule, write one recording.

Single writer: everything is written from the calling thread. The robot calls the session's
sink at its publishing rate while a procedure executes; on every call the session also drains
the microphone (``Microphone.read`` never blocks), so audio and state interleave in arrival
order (deterministic for the simulated pair).

Crash safety: the writer flushes each chunk (about one second of data) as it closes. Ctrl-C or
an exception stops the robot and finalises a valid file (the interrupted EP gets an ``end``
event with ``"interrupted": true``); after a hard kill the reader recovers everything up to the
last flushed chunk. Every exit that runs Python code writes the trial-level end record
``tactilecli.trial_end`` (``status`` complete | interrupted | failed, ``last_stamp_ns``); a
hard kill leaves none, which is how ``inspect`` and ``ingest`` tell an unfinished capture.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

from tactilecli.drivers.base import Microphone, Procedure, Robot
from tactilecli.drivers.schedule import Schedule, schedule_from_procedures
from tactilecli.errors import RecordingError, Terminated
from tactilecli.labels import TRANSIT
from tactilecli.recording import TOPICS, RecordingWriter

__all__ = ["FORMAT_VERSION", "Observer", "capture"]

FORMAT_VERSION = "1"
Observer = Callable[[str, int, Any], None]


class _Sink:
    def __init__(self, writer: RecordingWriter, mic: Microphone, observers: Sequence[Observer]) -> None:
        self.w, self.mic, self.obs = writer, mic, tuple(observers)
        self.n_audio = 0

    def _notify(self, topic: str, t_ns: int, payload: Any) -> None:
        for o in self.obs:
            o(topic, t_ns, payload)

    def drain(self, until_ns: int | None = None, *, final: bool = False) -> None:
        blocks = self.mic.stop() if final else self.mic.read(until_ns)
        for b in blocks:
            self.w.write_audio(int(b.t_ns), b.samples)
            self.n_audio += 1
            if self.obs:
                self._notify(TOPICS["audio"][0], int(b.t_ns), b.samples)

    def joint_state(self, t_ns: int, names: Sequence[str], position: Sequence[float],
                    velocity: Sequence[float], effort: Sequence[float]) -> None:
        self.w.write_joint_state(t_ns, names, position, velocity, effort)
        if self.obs:
            self._notify(TOPICS["joints"][0], t_ns, {"names": tuple(names), "position": tuple(position),
                                                     "velocity": tuple(velocity), "effort": tuple(effort)})

    def wrench(self, t_ns: int, force: Sequence[float], torque: Sequence[float]) -> None:
        self.w.write_wrench(t_ns, force=force, torque=torque)
        if self.obs:
            self._notify(TOPICS["wrench"][0], t_ns, {"force": tuple(force), "torque": tuple(torque)})
        self.drain()

    def wrench_k(self, t_ns: int, force: Sequence[float], torque: Sequence[float]) -> None:
        """The wrench estimate in the stiffness frame K (``K_F_ext_hat_K``), where a driver has it."""
        self.w.write_wrench_k(t_ns, force=force, torque=torque)
        if self.obs:
            self._notify(TOPICS["wrench_k"][0], t_ns, {"force": tuple(force), "torque": tuple(torque)})

    def series(self, stamps: Any, names: Sequence[str], position: Any, velocity: Any, effort: Any, wrench: Any,
               wrench_k: Any, twist: Any) -> Callable[[int], None] | None:
        """A publisher of a stretch of states known in advance (float64 arrays, one row per
        stamp; wrench, wrench_k, twist [n, 6]): ``step(k)`` for k = 0, 1, ... in order writes
        stamp k's joint state, wrench, K-frame wrench and twist and drains the microphone after
        the wrench, as the per-message calls do, from records packed in one go. None with
        observers (they get per-message payloads), or before the first message of each of
        these topics: use the per-message calls."""
        w = self.w
        if self.obs or not w.has_roles("joints", "wrench", "wrench_k", "velocity"):
            return None  # (packing would create a missing channel ahead of its first message)
        jc, jrec = w.pack_joint_states(stamps, names, position, velocity, effort)
        wc, wrec = w.pack_vector6_series("wrench", stamps, wrench[:, :3], wrench[:, 3:])
        kc, krec = w.pack_vector6_series("wrench_k", stamps, wrench_k[:, :3], wrench_k[:, 3:], frame_id="fr3_K")
        vc, vrec = w.pack_vector6_series("velocity", stamps, twist[:, :3], twist[:, 3:])
        tl = [int(t) for t in stamps]
        add, drain = w.add_record, self.drain

        def step(k: int) -> None:
            t = tl[k]
            add(jc, t, jrec[k])
            add(wc, t, wrec[k])
            drain()
            add(kc, t, krec[k])
            add(vc, t, vrec[k])

        return step

    def twist(self, t_ns: int, linear: Sequence[float], angular: Sequence[float]) -> None:
        self.w.write_twist(t_ns, linear=linear, angular=angular)
        if self.obs:
            self._notify(TOPICS["velocity"][0], t_ns, {"linear": tuple(linear), "angular": tuple(angular)})

    def event(self, t_ns: int, proc: Procedure, kind: str, extra: Mapping[str, Any] | None = None) -> None:
        params = {k: v for k, v in proc.params.items()}
        if extra:
            params.update(extra)
        self.w.write_ep_event(t_ns, ep=proc.ep, kind=kind, index=proc.index, params=params)
        if self.obs:
            self._notify(TOPICS["ep_event"][0], t_ns, {"ep": proc.ep, "kind": kind, "index": proc.index,
                                                       "params": params})


def capture(robot: Robot, microphone: Microphone, schedule: Schedule | Sequence[Procedure], out: str | Path, *,
            metadata: Mapping[str, Mapping[str, str]], observers: Iterable[Observer] = (),
            compression: str = "zstd", chunk_seconds: float = 1.0) -> Path:
    """Run ``schedule`` on ``robot`` while recording ``microphone``; write ``out`` (MCAP).

    Args:
        metadata: MCAP metadata records by name, e.g. ``{"tactilecli.object": {...},
            "tactilecli.trial": {...}}`` (str -> str). The session adds to ``tactilecli.trial``
            the driver and microphone facts, ``ep_schedule`` (JSON) and ``format_version``.
        observers: callables receiving each ``(topic, t_ns, payload)`` as it is written.
    Returns:
        ``out``. Every procedure is checked (``robot.check``) before the arm moves.
    """
    sched = schedule if isinstance(schedule, Schedule) else schedule_from_procedures(schedule)
    out = Path(out)
    if not out.parent.exists():
        raise RecordingError(f"--out {out}: folder {out.parent} does not exist")
    for name, record in metadata.items():
        if not isinstance(record, Mapping) or not all(isinstance(k, str) and isinstance(v, str)
                                                      for k, v in record.items()):
            raise RecordingError(f"metadata {name!r}: expected a str -> str mapping")
    robot.connect()
    try:
        for proc in sched.procedures:
            robot.check(proc)
        trial = dict(metadata.get("tactilecli.trial", {}))
        trial.setdefault("trial_id", out.stem)
        for k, v in {**dict(robot.facts()), **{f"mic_{k}": v for k, v in microphone.facts().items()}}.items():
            trial.setdefault(k, str(v))
        trial.setdefault("ep_schedule", sched.to_json())
        trial["format_version"] = FORMAT_VERSION
        with RecordingWriter(out, compression=compression, chunk_seconds=chunk_seconds) as writer:
            for name, record in metadata.items():
                if name != "tactilecli.trial":
                    writer.add_metadata(name, dict(record))
            writer.add_metadata("tactilecli.trial", trial)
            # No t_ns: the writer logs AudioInfo at the first sensor stamp (the recording's start).
            writer.write_audio_info(sample_rate=int(microphone.sample_rate), channels=int(microphone.channels))
            sink = _Sink(writer, microphone, list(observers))
            microphone.start(robot.clock_ns())
            current: Procedure | None = None
            done = 0
            try:
                # a driver that runs an EP's nearest feasible setting says what runs (franky)
                ran = getattr(robot, "executed_params", None) or (lambda p: None)
                for proc in sched.procedures:
                    current = proc
                    if proc.ep != TRANSIT:
                        sink.event(robot.clock_ns(), proc, "begin", ran(proc))
                    robot.execute(proc, sink)
                    sink.drain()
                    if proc.ep != TRANSIT:
                        sink.event(robot.clock_ns(), proc, "end", ran(proc))
                    current = None
                    done += 1
                sink.drain(final=True)
            except BaseException as exc:
                status = "interrupted" if isinstance(exc, KeyboardInterrupt) else "failed"
                try:
                    robot.stop()
                finally:
                    try:
                        if current is not None and current.ep != TRANSIT:
                            try:
                                t_end: int | None = robot.clock_ns()
                            except Exception:  # the link that failed the capture may not answer either
                                t_end = None
                            if t_end is not None:
                                sink.event(t_end, current, "end", {"interrupted": True})
                        sink.drain(final=True)
                    finally:
                        _end_record(writer, status, done, len(sched.procedures), current, exc, strict=False)
                raise
            _end_record(writer, "complete", done, len(sched.procedures), None, None, strict=True)
    except OSError as exc:
        raise RecordingError(f"{out}: cannot write ({exc})") from exc
    finally:
        robot.close()
    return out


def _end_record(writer: RecordingWriter, status: str, done: int, total: int, current: Procedure | None,
                exc: BaseException | None, *, strict: bool) -> None:
    """Write ``tactilecli.trial_end``: how the capture stopped and the last stamp written.

    ``strict`` False (an exit on an error or Ctrl-C): a failure to write it is swallowed so the
    original exception propagates; the recording then has no end record, as after a hard kill.
    """
    record = {"status": status, "last_stamp_ns": str(writer.last_stamp_ns or 0), "procedures_done": str(done),
              "procedures_total": str(total)}
    if current is not None:
        record["stopped_in"] = f"{current.ep} #{current.index}"
    if isinstance(exc, Terminated):
        record["reason"] = "interrupted (SIGTERM)"
    elif isinstance(exc, KeyboardInterrupt):
        record["reason"] = "interrupted (Ctrl-C / SIGINT)"
    elif exc is not None:
        record["reason"] = f"{type(exc).__name__}: {exc}"[:500]
    try:
        writer.add_metadata("tactilecli.trial_end", record)
    except (RecordingError, OSError):
        if strict:
            raise


