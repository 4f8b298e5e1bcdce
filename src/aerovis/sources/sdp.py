"""The parts of an SDP file (RFC 4566) an RTP video receiver needs: the video port, payload
type, codec, clock rate and the parameter sets a sender may give only there
(`sprop-parameter-sets` for H.264, `sprop-vps/sps/pps` for H.265), as `ffmpeg -f rtp
-sdp_file` or a camera's RTSP DESCRIBE writes them."""

from __future__ import annotations

import base64
import binascii
import re
from dataclasses import dataclass
from pathlib import Path

from aerovis.errors import InputError, UsageError

_MEDIA = re.compile(r"m=video\s+(\d+)\s+RTP/\S+\s+([\d ]+)")
_RTPMAP = re.compile(r"a=rtpmap:(\d+)\s+([\w.-]+)/(\d+)")
_FMTP = re.compile(r"a=fmtp:(\d+)\s+(.*)")
_CODEC_NAMES = {"H264": "h264", "H265": "h265", "HEVC": "h265"}


@dataclass(frozen=True)
class SdpVideo:
    """The video stream an SDP file describes."""

    port: int
    payload_type: int
    codec: str
    clock_rate: int
    parameter_sets: tuple[bytes, ...]


def read_sdp(path: Path) -> SdpVideo:
    """Parse `path`; a missing file is exit 3, one without an H.264/H.265 video stream 2."""
    try:
        text = path.read_text(errors="replace")
    except OSError as exc:
        raise InputError(f"cannot read --sdp {path}: {exc.strerror or exc}",
                         "check the path") from None
    return parse_sdp(text, str(path))


def parse_sdp(text: str, name: str = "SDP") -> SdpVideo:
    media = _MEDIA.search(text)
    if media is None:
        raise UsageError(f"--sdp {name}: no `m=video PORT RTP/AVP PT` line",
                         "give the SDP the sender wrote (ffmpeg -sdp_file, the camera's)")
    port, payload_type = int(media[1]), int(media[2].split()[0])
    after = text[media.end():]
    codec, clock = None, 90000
    for pt, encoding, rate in _RTPMAP.findall(after):
        if int(pt) == payload_type:
            codec = _CODEC_NAMES.get(encoding.upper())
            clock = int(rate)
            if codec is None:
                raise UsageError(f"--sdp {name}: payload type {pt} is {encoding}, which "
                                 "aerovis does not read", "send H.264 or H.265")
    if codec is None:
        raise UsageError(f"--sdp {name}: no a=rtpmap line for payload type {payload_type}",
                         "add `a=rtpmap:96 H264/90000` (or H265/90000)")
    parameters: list[bytes] = []
    for pt, values in _FMTP.findall(after):
        if int(pt) == payload_type:
            parameters += _parameter_sets(values, name)
    return SdpVideo(port, payload_type, codec, clock, tuple(parameters))


def _parameter_sets(fmtp: str, name: str) -> list[bytes]:
    found: list[bytes] = []
    for item in fmtp.split(";"):
        key, _, value = item.strip().partition("=")
        if key in ("sprop-parameter-sets", "sprop-vps", "sprop-sps", "sprop-pps"):
            for part in value.split(","):
                try:
                    found.append(base64.b64decode(part.strip(), validate=True))
                except (binascii.Error, ValueError):
                    raise UsageError(f"--sdp {name}: {key} is not base64",
                                     "give the SDP the sender wrote") from None
    return [unit for unit in found if unit]
