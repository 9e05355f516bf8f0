"""MCAP files from another writer (the mcap library): chunked or not, any compression, with or
without message indexes and summary; plus images on request."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap.writer import CompressionType, IndexType, Writer

from tactilecli.recording import RecordingWriter, read_recording
from tests.recording.conftest import write_trial


def _rewrite(src: Path, dst: Path, **opts: object) -> None:
    """Copy every schema, channel, message and metadata record of src with mcap's Writer."""
    with src.open("rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None
        msgs = list(reader.iter_messages(log_time_order=False))
        meta = list(reader.iter_metadata())
    with dst.open("wb") as out:
        w = Writer(out, **opts)  # type: ignore[arg-type]
        w.start(profile="ros2", library="mcap test")
        sids = {sid: w.register_schema(s.name, s.encoding, s.data) for sid, s in summary.schemas.items()}
        cids = {
            cid: w.register_channel(c.topic, c.message_encoding, sids[c.schema_id])
            for cid, c in summary.channels.items()
        }
        for _s, ch, m in msgs:
            w.add_message(cids[ch.id], m.log_time, m.data, m.publish_time, m.sequence)
        for md in meta:
            w.add_metadata(md.name, md.metadata)
        w.finish()


OPTIONS = {
    "zstd-indexed": {"compression": CompressionType.ZSTD, "chunk_size": 65536},
    "lz4-small-chunks": {"compression": CompressionType.LZ4, "chunk_size": 4096},
    "none-no-message-index": {"compression": CompressionType.NONE, "index_types": IndexType.NONE, "chunk_size": 65536},
    "unchunked": {"use_chunking": False},
    "no-summary-offsets-no-stats": {
        "chunk_size": 65536,
        "use_summary_offsets": False,
        "use_statistics": False,
        "repeat_channels": False,
        "repeat_schemas": False,
        "index_types": IndexType.NONE,
    },
}


@pytest.mark.parametrize("variant", sorted(OPTIONS))
def test_files_from_the_mcap_library(tmp_path: Path, variant: str) -> None:
    src = tmp_path / "src.mcap"
    truth = write_trial(src, seconds=1.5)
    dst = tmp_path / f"{variant}.mcap"
    _rewrite(src, dst, **OPTIONS[variant])
    rec = read_recording(dst)
    assert rec.warnings == ()
    np.testing.assert_array_equal(rec.wrench.values, truth["wrench"])
    np.testing.assert_array_equal(rec.audio.samples, truth["audio"])
    np.testing.assert_array_equal(rec.joints.position, truth["q"])
    assert len(rec.events) == 2 and rec.metadata["tactilecli.trial"]["trial_id"] == "t0"
    cut = tmp_path / "cut.mcap"
    data = dst.read_bytes()
    cut.write_bytes(data[: int(len(data) * 0.7)])
    rec = read_recording(cut)
    assert rec.warnings and rec.warnings[0].startswith("recovered ")
    n = rec.wrench.values.shape[0]
    np.testing.assert_array_equal(rec.wrench.values, truth["wrench"][:n])


def test_images_are_read_on_request(tmp_path: Path) -> None:
    path = tmp_path / "i.mcap"
    write_trial(path, seconds=1.1)
    frames = [bytes([0xFF, 0xD8, k, 0xFF, 0xD9]) for k in range(5)]
    with RecordingWriter(tmp_path / "j.mcap") as w:
        w.write_audio_info(sample_rate=44100, channels=1)
        w.write_audio(0, np.zeros((1024, 1), dtype=np.int16))
        w.write_wrench(0, (0, 0, 0), (0, 0, 0))
        w.write_twist(0, (0, 0, 0), (0, 0, 0))
        for k, f in enumerate(frames):
            w.write_image("/camera/wrist/image/compressed", k * 66_000_000, f, frame_id="wrist_camera")
    assert read_recording(tmp_path / "j.mcap").images == {}
    rec = read_recording(tmp_path / "j.mcap", images=True)
    stamps, got = rec.images["/camera/wrist/image/compressed"]
    assert got == frames and stamps.tolist() == [k * 66_000_000 for k in range(5)]
