"""H.265 wherever H.264 is read: video files, and udp:// as a raw stream (`--format h265`)
or in MPEG-TS, sent by FFmpeg on loopback. (rtp:// and tcp:// H.265: test_rtp, test_tcp.)"""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest

from live_tools import Aerovis, agreement, encode_clip, file_run, need
from udp_tools import free_udp_port


@pytest.fixture(scope="module")
def clip(tmp_path_factory) -> Path:
    return encode_clip(tmp_path_factory.mktemp("h265") / "short-h265.mp4", "h265", 60)


@pytest.fixture(scope="module")
def h264_records(tmp_path_factory) -> list[dict]:
    return file_run(str(encode_clip(tmp_path_factory.mktemp("h264") / "short.mp4", "h264",
                                    60)))


def test_an_h265_file_gives_the_detections_of_the_same_frames_in_h264(clip, h264_records):
    records = file_run(str(clip))
    assert len(records) == 60
    assert agreement(records, h264_records) >= 0.95


@pytest.mark.parametrize(("muxer", "stream_format"), [("mpegts", "auto"), ("hevc", "h265")])
def test_h265_over_udp(clip: Path, muxer: str, stream_format: str, h264_records) -> None:
    ffmpeg = need("ffmpeg")
    port = free_udp_port()
    aerovis = Aerovis(f"udp://127.0.0.1:{port}", "--timeout", "2", "--live", "every",
                      "--format", stream_format)
    aerovis.wait_until_listening()
    subprocess.run([ffmpeg, "-hide_banner", "-loglevel", "error", "-re", "-i", str(clip),
                    "-c", "copy", "-f", muxer, f"udp://127.0.0.1:{port}?pkt_size=1316"],
                   check=True, timeout=60)
    code, records, stderr = aerovis.finish()
    assert code == 4, stderr
    assert len(records) >= 55, stderr
    if muxer == "hevc":  # a raw stream has no clock: in order from the first frame
        records = [dict(r, t=i / 30) for i, r in enumerate(records)]
    else:
        records = [dict(r, t=r["t"] - records[0]["t"]) for r in records]
    assert agreement(records, h264_records) >= 0.95
