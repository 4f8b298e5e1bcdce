"""The bad-input catalogue: every command, every mistake a user or a script can make.

One row a case: the command line after `aerovis` (`{name}` is a file prepared in the work
folder, see `_prepare`), the exit code, and a part of the one line that must be printed.
Every row is also checked for what must never happen: a traceback, more than one line on
stderr, a partial JSON line on stdout, an input changed or a file half-written. Rows with
exit 0 are warnings: the run succeeds but must say what surprised it.

To add a case, add a row; to add a prepared file, add it to `_prepare`. Pipeline documents
are rows of their own (`Pipeline`): the text is written to `x.yaml` and `validate` reads it.
"""

from __future__ import annotations

import hashlib
import json
import os
import shlex
import shutil
import socket
import struct
import subprocess
import sys
import zlib
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import pytest

from aerovis.stages import REGISTRY

from conftest import CLIP, REPO, SAMPLES
from udp_tools import free_udp_port

SHARED_MODELS = REPO.parent / "shared" / "models"


@dataclass(frozen=True)
class Case:
    """One bad input: `argv` after `aerovis`, the exit code, a part of the one stderr line."""

    id: str
    argv: str
    code: int
    message: str
    #: Written to x.yaml in the work folder before the run.
    yaml: str | None = None
    #: Where a real process's stdout goes (e.g. /dev/full); None runs the CLI in-process. A
    #: process also shows what native libraries print on stderr themselves.
    stdout: str | None = None
    #: Records written before the failure are allowed on stdout (an input that broke off).
    partial: bool = False
    #: A path the case needs ({shared} is ../shared); the case is skipped without it.
    needs: str | None = None


def Pipeline(id: str, text: str, message: str) -> Case:
    """A pipeline document that `validate` must refuse with `message` (exit 2)."""
    return Case(f"pipeline: {id}", "validate x.yaml", 2, message, yaml=text)


HEAD = "version: 1\nstages:\n  - hsv_mask: {ranges: [[[0, 100, 20], [5, 255, 255]]]}\n"
TAIL = "  - contours: {}\n  - emit: {}\n"
BOMB = ("a: &a [x, x, x, x, x, x, x, x, x]\n"
        + "".join(f"{b}: &{b} [{', '.join([f'*{a}'] * 9)}]\n"
                  for a, b in zip("abcdefgh", "bcdefghi", strict=True))
        + "version: 1\nstages: [*i]\n")
DET = "detect {image} -p entry-points"  # a metric-capable pipeline on a picture

CASES: list[Case] = [
    # the command line itself
    Case("root: unknown command", "frobnicate", 2, "No such command 'frobnicate'"),
    Case("root: unknown option", "--frobnicate", 2, "No such option: --frobnicate"),
    Case("stages: unknown option", "stages --bogus", 2, "No such option: --bogus"),
    Case("pipelines: extra argument", "pipelines extra", 2, "unexpected extra argument"),
    Case("models: unknown option", "models --bogus", 2, "No such option: --bogus"),
    Case("validate: no pipeline", "validate", 2, "Missing argument 'pipeline'"),
    Case("calibrate: no picture", "calibrate", 2, "Missing argument 'IMAGE'"),
    Case("detect: no input", "detect", 2, "Missing argument"),
    # detect: options
    Case("detect: stride 0", "detect {clip} --stride 0", 2, "Invalid value for '--stride'"),
    Case("detect: max-frames not a number", "detect {clip} --max-frames many", 2,
         "Invalid value for '--max-frames'"),
    Case("detect: negative start", "detect {clip} --start -1", 2, "Invalid value for '--start'"),
    Case("detect: timeout 0", "detect {clip} --timeout 0", 2, "Invalid value for '--timeout'"),
    Case("detect: negative tolerance", "detect {clip} --distance-tolerance -1", 2,
         "Invalid value for '--distance-tolerance'"),
    Case("detect: unknown pipeline name", "detect {clip} -p no-such-pipeline", 2,
         "no shipped pipeline named"),
    Case("detect: pipeline file missing", "detect {clip} -p missing/p.yaml", 2,
         "pipeline file not found"),
    Case("detect: pipeline is a video", "detect {clip} -p ./clip.mp4", 2, "is not UTF-8 text"),
    Case("detect: pipeline too large", "detect {clip} -p big.yaml", 2, "too large for a pipeline"),
    Case("detect: anchor bomb pipeline", "detect {clip} -p bomb.yaml", 2, "expands to more than"),
    # detect: inputs
    Case("detect: missing file", "detect {clip} missing.mp4", 3, "no such file or folder"),
    Case("detect: folder without images", "detect {clip} empty", 3, "no images in folder"),
    Case("detect: folder of notes", "detect notes", 3, "no images in folder"),
    Case("detect: text named .mp4", "detect {clip} text.mp4", 3, "cannot be opened as a video"),
    Case("detect: empty .mp4", "detect empty.mp4", 3, "cannot be opened as a video"),
    Case("detect: unknown codec (a process: OpenCV's own log)", "detect codec.mp4", 3,
         "codec.mp4: cannot be opened as a video", stdout=os.devnull),
    Case("detect: empty glob", "detect {clip} '*.nothing'", 3, "no files match"),
    Case("detect: /dev/null", "detect /dev/null", 3, "/dev/null is a character device"),
    Case("detect: a named pipe", "detect fifo", 3, "fifo is a pipe"),
    Case("detect: stdin", "detect -", 2, "does not read video from stdin"),
    Case("detect: http", "detect http://192.0.2.1/stream", 2, "http:// is not a source"),
    Case("detect: truncated video", "detect cut.mp4 -q", 3, "truncated or corrupt", partial=True),
    Case("detect: text named .png", "detect text.png -q", 3, "could not be decoded", partial=True),
    Case("detect: folder of one broken image", "detect onebroken -q", 3,
         "onebroken/b.png could not be decoded as an image"),
    Case("detect: truncated jpeg", "detect cut.jpg -q", 3, "could not be decoded", partial=True),
    Case("detect: broken image in a folder", "detect broken -q", 3, "could not be decoded",
         partial=True),
    # POSIX names are bytes: one that is not UTF-8 (\udcff is the byte 0xff as Python holds
    # it) crashed OpenCV's process and could not be written in the JSON output.
    Case("detect: image name not UTF-8", "detect bad\udcffname.png", 3, "is not valid UTF-8"),
    Case("detect: video name not UTF-8", "detect v\udcff.mp4", 3, "is not valid UTF-8"),
    Case("detect: folder holding a name not UTF-8", "detect mixednames", 0,
         "skipped 1 file(s) whose names are not valid UTF-8"),
    Case("tune: --roi on a folder", "tune notes --roi 1,1,5,5", 3,
         "notes is a folder: --roi marks the object on one picture"),
    Case("tune: image name not UTF-8",
         "tune bad\udcffname.png --roi 1,1,5,5 -p red-obstacle-paper", 3, "is not valid UTF-8"),
    Case("calibrate: image name not UTF-8", "calibrate bad\udcffname.png --area 0.22 --dist 1",
         3, "is not valid UTF-8"),
    Case("detect: --annotate a name not UTF-8", "detect {image} --annotate ann\udcffdir", 3,
         "the name is not valid UTF-8"),
    Case("detect: --out a name not UTF-8", "detect {image} --out o\udcff.jsonl", 3,
         "the name is not valid UTF-8"),
    Case("detect: image over OpenCV's pixel limit", "detect huge.png -q", 3,
         "larger than OpenCV decodes", partial=True),
    # detect: outputs
    Case("detect: --out is the input", "detect {image} --out image.png", 2, "one of the inputs"),
    Case("detect: --out ./input", "detect image.png --out ./image.png", 2, "one of the inputs"),
    Case("detect: --out a symlink to it", "detect {image} --out link.png", 2,
         "one of the inputs (it is image.png)"),
    Case("detect: --out a hard link", "detect {image} --out hard.png", 2, "one of the inputs"),
    Case("detect: --out an image of a folder", "detect broken --out broken/a.png", 2,
         "one of the inputs"),
    Case("detect: --out the pipeline", "detect {clip} -p p.yaml --out p.yaml", 2,
         "one of the inputs"),
    Case("detect: --out the calibration", DET + " -c cal.yaml --distance 2 --out cal.yaml", 2,
         "one of the inputs"),
    Case("detect: --out twice", "detect {image} --out a.jsonl --out ./a.jsonl", 2, "named twice"),
    Case("detect: --out - twice", "detect {image} --out - --out -", 2, "named twice"),
    Case("detect: --out in a missing folder", "detect {image} --out nowhere/x.jsonl", 3,
         "folder nowhere does not exist"),
    Case("detect: --out a folder", "detect {image} --out outdir", 3, "it is a folder"),
    Case("detect: second --out unwritable", "detect {image} --out a.jsonl --out nowhere/b.jsonl",
         3, "folder nowhere does not exist"),
    Case("detect: --out /dev/full", "detect {image} --out /dev/full", 3,
         "No space left on device"),
    Case("detect: stdout on a full disk", "detect {image}", 3, "cannot write to stdout",
         stdout="/dev/full"),
    Case("stages: stdout on a full disk", "stages", 3, "No space left", stdout="/dev/full"),
    Case("detect: --live on a file", "detect {clip} --live every", 2,
         "--live is for live inputs"),
    Case("detect: --format on a file", "detect {clip} --format mpegts", 2,
         "--format is for udp:// inputs"),
    Case("detect: --reconnect on a file", "detect {clip} --reconnect 2", 2,
         "--reconnect is for live inputs"),
    Case("detect: --out ''", "detect {image} --out ''", 2, "--out is empty"),
    Case("detect: --annotate ''", "detect {image} --annotate ''", 2, "--annotate is empty"),
    Pipeline("a key for a stage that takes none", HEAD + "  - contours: {}\n"
             "  - enclosing_circle: {}\n  - emit: {}\n  - steering: {foo: 1}\n",
             "unknown key 'foo': this takes no parameters"),
    Case("detect: --out tcp://", "detect {image} --out tcp://127.0.0.1:9000", 2,
         "aerovis does not send to tcp://"),
    Case("detect: --annotate rtsp://", "detect {image} --annotate rtsp://127.0.0.1/live", 2,
         "aerovis does not send to rtsp://"),
    Case("detect: --events-only with no events stage",
         "detect {image} --events-only -p red-obstacle-paper", 2, "has no events stage"),
    Case("detect: --out udp without port", "detect {clip} --out udp://127.0.0.1", 2,
         "malformed --out"),
    Case("detect: --out udp host unknown", "detect {clip} --out udp://no-such-host.invalid:9000",
         2, "does not resolve"),
    # detect: live stream arguments
    Case("detect: udp without port", "detect udp://127.0.0.1", 2, "malformed stream URL"),
    Case("detect: udp port too large", "detect udp://127.0.0.1:70000", 2, "outside 1..65535"),
    Case("detect: udp host name", "detect udp://example:5000", 2, "is not an IP address"),
    Case("detect: unknown --live", "detect udp://@:{port} --live sometimes", 2,
         "unknown --live policy"),
    Case("detect: unknown --format", "detect udp://@:{port} --format mkv", 2, "unknown --format"),
    Case("detect: udp port in use", "detect udp://127.0.0.1:{busy_port}", 3,
         "cannot listen on UDP port"),
    Case("detect: --codec with udp", "detect udp://@:{port} --codec h265", 2,
         "--codec is for rtp:// and tcp:// inputs; for raw H.265 over udp:// give --format h265"),
    # detect: rtp://, tcp://, srt://
    Case("detect: rtp without port", "detect rtp://127.0.0.1", 2, "write rtp://@:PORT"),
    Case("detect: rtp port too large", "detect rtp://@:70000", 2, "outside 1..65535"),
    Case("detect: rtp host name", "detect rtp://drone:5600", 2, "is not an IP address"),
    Case("detect: rtp port in use", "detect rtp://127.0.0.1:{busy_port}", 3,
         "cannot listen on UDP port"),
    Case("detect: rtp unknown --codec", "detect rtp://@:{port} --codec vp8", 2,
         "unknown --codec 'vp8'; use h264 or h265"),
    Case("detect: rtp payload type too large", "detect rtp://@:{port} --rtp-payload-type 200",
         2, "Invalid value for '--rtp-payload-type'"),
    Case("detect: rtp --sdp missing", "detect rtp://@:{port} --sdp nosuch.sdp", 3,
         "cannot read --sdp nosuch.sdp"),
    Case("detect: rtp --sdp without video", "detect rtp://@:{port} --sdp x.yaml", 2,
         "no `m=video PORT RTP/AVP PT` line", yaml="v=0\nm=audio 5004 RTP/AVP 0\n"),
    Case("detect: rtp --sdp contradicts --codec", "detect rtp://@:{port} --sdp x.yaml --codec h264",
         2, "--codec h264 contradicts --sdp x.yaml (h265)",
         yaml="v=0\nm=video 0 RTP/AVP 96\na=rtpmap:96 H265/90000\n"),
    Case("detect: --sdp without rtp", "detect {clip} --sdp x.yaml", 2,
         "--sdp is for rtp:// inputs", yaml="v=0\n"),
    Case("detect: tcp without port", "detect tcp://192.168.1.1", 2,
         "write tcp://HOST:PORT, e.g. tcp://192.168.1.1:5555"),
    Case("detect: tcp port zero", "detect tcp://192.168.1.1:0", 2, "outside 1..65535"),
    Case("detect: tcp unknown --framing", "detect tcp://127.0.0.1:5555 --framing mpegts", 2,
         "unknown --framing 'mpegts'; use raw or pave"),
    Case("detect: --framing without tcp", "detect udp://@:{port} --framing pave", 2,
         "--framing is for tcp:// inputs"),
    Case("detect: srt", "detect srt://127.0.0.1:9000", 2,
         "aerovis does not read SRT (the FFmpeg inside PyAV is built without it); relay it "
         "to UDP"),
    # detect: RTSP and RTMP URLs (the servers' refusals: tests/test_rtsp.py, test_rtmp.py)
    Case("detect: rtsp without host", "detect rtsp:///live", 2, "it names no host"),
    Case("detect: rtsp port too large", "detect rtsp://127.0.0.1:70000/live", 2,
         "the port is not a number in 1..65535"),
    Case("detect: rtsp port not a number", "detect rtsp://cam:port/live", 2,
         "the port is not a number"),
    Case("detect: rtsp with a space", "detect 'rtsp://cam/live stream'", 2, "contains a space"),
    Case("detect: rtsp password masked", "detect rtsp://pilot:hunter2@:554/live", 2,
         "'rtsp://pilot:***@:554/live': it names no host"),
    Case("detect: unknown --rtsp-transport", "detect rtsp://127.0.0.1/live --rtsp-transport quic",
         2, "unknown --rtsp-transport 'quic'; use tcp or udp"),
    Case("detect: rtmp without application", "detect rtmp://@:1935", 2, "malformed RTMP URL"),
    Case("detect: rtmp with a path too deep", "detect rtmp://@:1935/live/a/b", 2,
         "malformed RTMP URL 'rtmp://@:1935/live/***'"),
    Case("detect: rtmp host name", "detect rtmp://drone.example/live/key", 2,
         "is not an IP address of this machine"),
    Case("detect: rtmp port too large", "detect rtmp://@:70000/live/key", 2,
         "port 70000 in 'rtmp://@:70000/live/***' is outside 1..65535"),
    # detect: metric inputs
    Case("detect: distance without calibration", DET + " --distance 2", 2,
         "need a calibration"),
    Case("detect: distance log without calibration", DET + " --distance-log log.csv", 2,
         "need a calibration"),
    Case("detect: distance 0", DET + " -c cal.yaml --distance 0", 2,
         "--distance must be a positive number"),
    Case("detect: negative distance", DET + " -c cal.yaml --distance -2", 2,
         "--distance must be a positive number"),
    Case("detect: distance beyond 100 km", DET + " -c cal.yaml --distance 1e308", 2,
         "--distance must be a positive number of metres up to 100000"),
    Case("detect: distance log entry beyond 100 km", DET + " -c cal.yaml --distance-log far.csv",
         2, "distance_m must be > 0 and at most 100000"),
    Case("detect: focal length below 1 px", DET + " -c tinyfocal.yaml", 2,
         "focal lengths between 1 and 1e+07 px"),
    Case("detect: distance not a number", DET + " --distance two", 2,
         "Invalid value for '--distance'"),
    Case("detect: distance and log", DET + " --distance 2 --distance-log empty.csv", 2,
         "not both"),
    Case("detect: distance log missing", DET + " --distance-log missing.csv", 2,
         "distance log not found"),
    Case("detect: distance log empty", DET + " --distance-log empty.csv", 2, "has no entries"),
    Case("detect: distance log garbled", DET + " --distance-log garbled.csv", 2,
         "needs a number `t` and `distance_m`"),
    Case("detect: distance log bad JSON", DET + " --distance-log bad.jsonl", 2, "invalid JSON"),
    Case("detect: calibration missing", DET + " -c missing.yaml", 2,
         "calibration file not found"),
    Case("detect: not a calibration", DET + " -c notcal.yaml", 2, "is not an aerovis calibration"),
    Case("detect: calibration without focal", DET + " -c nofocal.yaml", 2, "is malformed"),
    Case("detect: infinite focal length", DET + " -c infinite.yaml", 2,
         "must be positive and finite"),
    Case("detect: calibration source a list", DET + " -c badsource.yaml", 2,
         "`source` must be a mapping"),
    Case("detect: calibration is a picture", DET + " -c wall.jpg", 2, "cannot read calibration"),
    Case("detect: calibration is a folder", DET + " -c outdir", 2,
         "calibration outdir is a folder"),
    Case("detect: calibration is /dev/null", DET + " -c /dev/null", 2,
         "is not an aerovis calibration"),
    Case("detect: distance log is a video", DET + " -c cal.yaml --distance-log clip.mp4", 2,
         "cannot read distance log"),
    Case("detect: distance log is a folder", DET + " -c cal.yaml --distance-log outdir", 2,
         "cannot read distance log"),
    Case("detect: calibration of another aspect", "detect four-three.png -p entry-points "
         "-c cal.yaml --distance 2", 2, "another aspect ratio"),
    # detect: surprises that are warnings (exit 0)
    Case("detect: start beyond the end", "detect {clip} --start 100000", 0,
         "--start 100000 is at or beyond its end of 150 frame(s)"),
    Case("detect: distance unused", "detect {image} -c cal.yaml --distance 2", 0,
         "has no stage that works in metres"),
    Case("detect: bad pipeline", "detect -p x.yaml does-not-matter.mp4", 2,
         "x.yaml:4: stages[1].morphology.iterations: must be >= 0",
         yaml=HEAD + "  - morphology: {op: erode, iterations: -1}\n" + TAIL),
    Case("detect: pipeline with an unknown stage", "detect -p x.yaml does-not-matter.mp4", 2,
         "unknown stage 'hsvmask'", yaml="version: 1\nstages:\n  - hsvmask: {}\n"),
    Case("detect: frame smaller than HOG's window", "detect small.png -p person-hog", 0,
         "frame smaller than HOG's 64x128 window"),
    # validate
    Case("validate: a folder", "validate ./outdir/", 2, "pipeline ./outdir/ is a folder"),
    Case("validate: missing file", "validate missing.yaml", 2, "pipeline file not found"),
    Case("validate: anchor bomb", "validate bomb.yaml", 2, "expands to more than 10000 values"),
    Case("validate: nested too deeply", "validate deep.yaml", 2, "nested too deeply"),
    Case("validate: /dev/null", "validate /dev/null", 2, "the file is empty"),
    Case("validate: calibration missing", "validate red-obstacle -c missing.yaml", 2,
         "calibration file not found"),
    Case("validate: dnn model missing", "validate x.yaml", 2, "model file not found",
         yaml="version: 1\nstages:\n  - dnn_detect: {profile: yolo-fastest-coco, "
         "model: missing.weights, config: x.cfg}\n"),
    Case("validate: unknown model profile", "validate x.yaml", 2,
         "no model profile 'no-such-profile'",
         yaml="version: 1\nstages:\n  - dnn_detect: {profile: no-such-profile}\n"),
    Case("validate: profile missing a field", "validate x.yaml", 2, "model profile",
         yaml="version: 1\nstages:\n  - dnn_detect: {profile: broken-profile.yaml}\n"),
    Case("validate: a profile that is a text file", "validate x.yaml", 2,
         "notes/flight.txt: not a profile (a YAML mapping",
         yaml="version: 1\nstages:\n  - dnn_detect: {profile: notes/flight.txt}\n"),
    Case("validate: a profile that is a picture", "validate x.yaml", 2,
         "image.png: not UTF-8 text (0x89 at offset 0)",
         yaml="version: 1\nstages:\n  - dnn_detect: {profile: image.png}\n"),
    Case("validate: model package not installed", "validate x.yaml", 2,
         "is not installed; pip install my-model",
         yaml="version: 1\nstages:\n  - dnn_detect: {profile: uninstalled-profile.yaml}\n"),
    Case("validate: bad tiles", "validate x.yaml", 2, "must match",
         yaml="version: 1\nstages:\n  - dnn_detect: {profile: yolo-fastest-coco, tiles: 3by3}\n"),
    Case("validate: unknown class", "validate x.yaml", 2, "class 'persn' is not one",
         needs="{shared}/models/yolo-fastest-1.1/yolo-fastest-1.1.weights",
         yaml="version: 1\nstages:\n  - dnn_detect: {profile: yolo-fastest-coco, model: "
         "{yolo}.weights, config: {yolo}.cfg, classes: [persn]}\n"),
    Case("validate: cfg and weights differ", "validate x.yaml", 2, "the cfg and the weights do "
         "not match", needs="{shared}/models/yolo-fastest-1.1/yolo-fastest-1.1.weights",
         yaml="version: 1\nstages:\n  - dnn_detect: {profile: yolo-fastest-coco, model: "
         "{yolo}.weights, config: {yolo}_body.cfg}\n"),
    # calibrate
    Case("calibrate: nothing found", "calibrate bare.jpg --area 0.22 --dist 1 --out c.yaml", 2,
         "found no object"),
    Case("calibrate: area 0", "calibrate reference.jpg --area 0 --dist 1 --out c.yaml", 2,
         "--area must be a positive number"),
    Case("calibrate: negative distance", "calibrate reference.jpg --area 0.22 --dist -1 "
         "--out c.yaml", 2, "--dist must be a positive number"),
    Case("calibrate: no distance", "calibrate reference.jpg --area 0.22 --out c.yaml", 2,
         "give --area and --dist"),
    Case("calibrate: two reference pictures", "calibrate reference.jpg bare.jpg --area 0.22 "
         "--dist 1 --out c.yaml", 2, "takes one picture, got 2"),
    Case("calibrate: missing picture", "calibrate missing.jpg --area 0.22 --dist 1 --out c.yaml",
         3, "no such image"),
    Case("calibrate: text picture", "calibrate text.png --area 0.22 --dist 1 --out c.yaml", 3,
         "cannot be decoded as an image"),
    Case("calibrate: units giving no camera", "calibrate reference.jpg --area 1e-300 "
         "--dist 1e300 --out c.yaml", 2, "check the units"),
    Case("calibrate: bad roi", "calibrate reference.jpg --area 0.22 --dist 1 --roi 1,2,3 "
         "--out c.yaml", 2, "--roi must be"),
    Case("calibrate: chessboard without square", "calibrate reference.jpg --chessboard 9x6", 2,
         "needs --square-m"),
    Case("calibrate: chessboard not COLSxROWS", "calibrate reference.jpg --chessboard nine "
         "--square-m 0.025", 2, "--chessboard must be"),
    Case("calibrate: one chessboard view", "calibrate reference.jpg --chessboard 9x6 "
         "--square-m 0.025 --out c.yaml", 2, "needs at least 3 pictures, got 1"),
    Case("calibrate: two chessboard views", "calibrate reference.jpg bare.jpg --chessboard 9x6 "
         "--square-m 0.025 --out c.yaml", 2, "needs at least 3 pictures, got 2"),
    Case("calibrate: both ways at once", "calibrate reference.jpg bare.jpg wall.jpg "
         "--chessboard 9x6 --square-m 0.025 --area 0.22 --dist 1", 2, "two ways to calibrate"),
    Case("calibrate: chessboard folder", "calibrate notes --chessboard 9x6 --square-m 0.025",
         3, "notes is a folder, not a picture; give the pictures themselves, e.g. notes/*.png"),
    Case("calibrate: chessboard picture of a few pixels", "calibrate speck.png speck.png "
         "speck.png --chessboard 9x6 --square-m 0.025", 2,
         "speck.png is 5x5 px, too small to hold a chessboard"),
    Case("calibrate: --square-m without --chessboard", "calibrate reference.jpg --area 0.22 "
         "--dist 1 --square-m 0.025", 2, "--square-m is the chessboard's square"),
    Case("calibrate: a folder for a picture", "calibrate broken --area 0.22 --dist 1", 3,
         "broken is a folder, not a picture"),
    Case("detect: a calibration that is a PNG", DET + " -c image.png --distance 2", 2,
         "not UTF-8 text (0x89 at offset 0)"),
    Case("calibrate: a camera name that is a path", "calibrate reference.jpg --area 0.22 "
         "--dist 1 --camera sub/cam", 2, "a camera name is letters"),
    Case("calibrate: an empty camera name", "calibrate reference.jpg --area 0.22 --dist 1 "
         "--camera ''", 2, "a camera name is letters"),
    Case("detect: udp input on an address not this machine's",
         "detect udp://192.0.2.1:{port} --timeout 1", 3, "is not one of this machine's"),
    Case("calibrate: a square of 1e308 m", "calibrate reference.jpg bare.jpg wall.jpg "
         "--chessboard 9x6 --square-m 1e308 --out c.yaml", 2, "--square-m must be a positive"),
    Case("calibrate: a board of 10,100 corners", "calibrate reference.jpg bare.jpg wall.jpg "
         "--chessboard 101x100 --square-m 0.025 --out c.yaml", 2, "inner corners"),
    Case("calibrate: no chessboard in the views", "calibrate reference.jpg bare.jpg wall.jpg "
         "--chessboard 9x6 --square-m 0.025 --out c.yaml", 2, "no 9x6 chessboard found"),
    Case("calibrate: existing default file", "calibrate reference.jpg --area 0.22 --dist 1", 2,
         "calibrations/camera-1280x720.yaml already exists"),
    Case("calibrate: existing --out", "calibrate reference.jpg --area 0.22 --dist 1 "
         "--out cal.yaml", 2, "cal.yaml already exists"),
    Case("calibrate: --out is the picture", "calibrate reference.jpg --area 0.22 --dist 1 "
         "--out ./reference.jpg --force", 2, "one of the inputs"),
    Case("calibrate: --out a folder", "calibrate reference.jpg --area 0.22 --dist 1 "
         "--out outdir --force", 3, "cannot write calibration outdir"),
    # pipeline documents (moved here from test_pipeline_loader.py)
    # An unknown key inside a nested mapping is told that mapping's keys, not the stage's.
    Pipeline("unknown key in a nested mapping", "version: 1\nstages:\n  - gray\n"
             "  - intensity_mask: {dark: {foo: 1}}\n" + TAIL,
             "dark: unknown key 'foo'; valid keys: percentile, factor, weak_factor, local"),
    Pipeline("unknown key in a list item", HEAD + TAIL + "  - events: {rules: [{event: "
             "appeared, label: obstacle, fro_frames: 3}]}\n",
             "(did you mean 'for_frames'?); valid keys: event, name, label, for_frames"),
    # Sizes that passed validation and then ran out of memory or overflowed in a stage.
    Pipeline("a frame wider than any", HEAD + "  - contours: {}\n  - frame_edges: "
             "{min_frame_px: .inf}\n  - emit: {}\n", "must be <= 256"),
    Pipeline("an opening a billion px wide", HEAD + "  - contours: {}\n  - hole_rims: "
             "{open_px: 1000000000}\n  - emit: {}\n", "must be <= 64"),
    Pipeline("an infinite drone", HEAD + "  - contours: {}\n  - metric_area: {drone: "
             "{width_m: .inf, height_m: 0.1}}\n  - emit: {}\n", "must be <= 100"),
    Pipeline("negative iterations", HEAD + "  - morphology: {op: erode, iterations: -1}\n" + TAIL,
             "x.yaml:4: stages[1].morphology.iterations: must be >= 0 (got -1)"),
    Pipeline("wrong type", HEAD + "  - morphology: {op: erode, iterations: two}\n" + TAIL,
             "x.yaml:4: stages[1].morphology.iterations: must be a whole number (got 'two')"),
    Pipeline("float for an int", HEAD + "  - morphology: {op: erode, iterations: 2.0}\n" + TAIL,
             "stages[1].morphology.iterations: must be a whole number (got 2.0)"),
    Pipeline("hue above 179",
             "version: 1\nstages:\n  - hsv_mask: {ranges: [[[0, 100, 20], [180, 255, 255]]]}\n"
             + TAIL, "x.yaml:3: stages[0].hsv_mask.ranges[0][1]: hue must be in 0..179"),
    Pipeline("saturation above 255", "version: 1\nstages:\n  - hsv_mask:\n      ranges:\n"
             "        - [[0, 100, 20], [5, 256, 255]]\n" + TAIL,
             "x.yaml:5: stages[0].hsv_mask.ranges[0][1]: saturation must be in 0..255, got 256"),
    Pipeline("negative value bound",
             "version: 1\nstages:\n  - hsv_mask: {ranges: [[[0, 100, -1], [5, 255, 255]]]}\n"
             + TAIL, "value must be in 0..255, got -1"),
    Pipeline("bound with two channels",
             "version: 1\nstages:\n  - hsv_mask: {ranges: [[[0, 100], [5, 255, 255]]]}\n" + TAIL,
             "stages[0].hsv_mask.ranges[0][0]: must have at least 3 items"),
    Pipeline("unknown stage", "version: 1\nstages:\n  - hsvmask: {}\n",
             "x.yaml:3: stages[0]: unknown stage 'hsvmask' (did you mean 'hsv_mask'?); "
             "valid stages: " + ", ".join(sorted(REGISTRY))),
    Pipeline("unknown key", HEAD + "  - morphology: {op: erode, iteration: 2}\n" + TAIL,
             "x.yaml:4: stages[1].morphology: unknown key 'iteration' (did you mean "
             "'iterations'?); valid keys: op, kernel_px, shape, iterations"),
    Pipeline("bad choice", HEAD + "  - contours: {keep: biggest}\n  - emit: {}\n",
             "stages[1].contours.keep: must be one of 'largest', 'top_k' or 'all' (got 'biggest')"),
    Pipeline("missing required", HEAD + "  - morphology: {iterations: 2}\n" + TAIL,
             "x.yaml:4: stages[1].morphology.op: is required"),
    Pipeline("empty stages", "version: 1\nstages: []\n",
             "x.yaml:2: stages: the pipeline has no stages"),
    Pipeline("no stages key", "version: 1\nname: x\n", "x.yaml:1: stages: the pipeline has no"),
    Pipeline("empty file", "", "x.yaml: the file is empty"),
    Pipeline("only a comment", "# nothing\n", "x.yaml: the file is empty"),
    Pipeline("not a mapping", "- emit\n", "a pipeline must be a mapping"),
    Pipeline("invalid YAML", HEAD.rstrip("}\n") + "\n", "x.yaml:4:1: invalid YAML:"),
    Pipeline("tab indentation", "version: 1\nstages:\n\t- emit\n", "x.yaml:3:1: invalid YAML:"),
    Pipeline("duplicate key", "version: 1\nversion: 1\nstages: [emit]\n",
             "x.yaml:2: duplicate key"),
    Pipeline("recursive alias", "version: 1\nstages: &a [*a]\n", "an alias refers to itself"),
    Pipeline("anchor bomb", BOMB, "x.yaml: the document expands to more than 10000 values"),
    Pipeline("no version", "stages: [emit]\n", "missing `version`"),
    Pipeline("future version", "version: 2\nstages: [emit]\n",
             "x.yaml:1: version: unsupported version 2"),
    Pipeline("float version", "version: 1.0\nstages: [emit]\n", "unsupported version 1.0"),
    Pipeline("unknown top-level key", "version: 1\nsteps: []\n", "x.yaml:2: steps: unknown key"),
    Pipeline("stage item with two names", "version: 1\nstages:\n  - {contours: {}, emit: {}}\n",
             "x.yaml:3: stages[0]: each stage"),
    Pipeline("parameters not a mapping", "version: 1\nstages:\n  - emit: obstacle\n",
             "stages[0].emit: parameters must be a mapping"),
    Pipeline("reads before written", "version: 1\nstages:\n  - contours: {}\n  - emit: {}\n",
             "x.yaml:3: stages[0].contours: reads `mask`, which no earlier stage writes; "
             "put one of hsv_hysteresis, hsv_mask, intensity_mask before it"),
    Pipeline("nothing emitted", HEAD + "  - contours: {}\n", "no stage writes detections"),
    Pipeline("max below min area",
             HEAD + "  - contours: {min_area_px: 50, max_area_px: 10}\n  - emit: {}\n",
             "stages[1].contours: max_area_px must not be below min_area_px"),
    Pipeline("saturation range reversed",
             "version: 1\nstages:\n  - hsv_mask: {ranges: [[[0, 200, 20], [5, 100, 255]]]}\n"
             + TAIL, "lower saturation and value must not exceed the upper ones"),
    Pipeline("empty label", HEAD + "  - contours: {}\n  - emit: {label: ''}\n",
             "stages[2].emit.label"),
    Pipeline("metric area without calibration", HEAD + "  - contours: {}\n  - metric_area: {}\n"
             "  - emit: {}\n", "metric_area needs a calibration"),
]


def _write_picture(path: Path, size: tuple[int, int]) -> None:
    image = np.full((size[1], size[0], 3), 185, np.uint8)
    cv2.rectangle(image, (size[0] // 3, size[1] // 3), (size[0] // 2, size[1] // 2),
                  (40, 40, 40), -1)
    assert cv2.imwrite(str(path), image)


def _png_header_only(width: int, height: int) -> bytes:
    """A small PNG whose header claims `width` x `height` (its data is a few zero rows)."""
    def chunk(kind: bytes, data: bytes) -> bytes:
        return (struct.pack(">I", len(data)) + kind + data
                + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF))
    header = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header)
            + chunk(b"IDAT", zlib.compress(bytes(1000))) + chunk(b"IEND", b""))


def _prepare(folder: Path) -> None:
    """The files the rows name, all small, in one folder the rows run in."""
    shutil.copy(CLIP, folder / "clip.mp4")
    shutil.copy(SAMPLES / "images" / "01-disc-near.png", folder / "image.png")
    facades = SAMPLES / "facades"
    for name, target in (("calibration-type1-1m.jpg", "reference.jpg"),
                         ("plain-bare-3m.jpg", "bare.jpg"), ("plain-2m.jpg", "wall.jpg")):
        shutil.copy(facades / name, folder / target)
    shutil.copy(REPO / "calibrations" / "sample-1280x720.yaml", folder / "cal.yaml")
    shutil.copy(REPO / "pipelines" / "red-obstacle.yaml", folder / "p.yaml")
    (folder / "link.png").symlink_to("image.png")
    os.link(folder / "image.png", folder / "hard.png")
    data = CLIP.read_bytes()
    (folder / "cut.mp4").write_bytes(data[: len(data) // 2])
    (folder / "codec.mp4").write_bytes(data.replace(b"avc1", b"xxxx"))
    (folder / "text.mp4").write_text("plain text, not a video\n")
    (folder / "empty.mp4").write_bytes(b"")
    (folder / "text.png").write_text("plain text, not an image\n")
    jpeg = (facades / "plain-2m.jpg").read_bytes()
    (folder / "cut.jpg").write_bytes(jpeg[: len(jpeg) // 2])
    (folder / "broken").mkdir()
    shutil.copy(folder / "image.png", folder / "broken" / "a.png")
    (folder / "broken" / "b.png").write_bytes(b"\x89PNG broken")
    (folder / "onebroken").mkdir()
    (folder / "onebroken" / "b.png").write_bytes(b"\x89PNG broken")
    (folder / "empty").mkdir()
    shutil.copy(folder / "image.png", folder / "bad\udcffname.png")
    shutil.copy(CLIP, folder / "v\udcff.mp4")
    (folder / "mixednames").mkdir()
    shutil.copy(folder / "image.png", folder / "mixednames" / "a.png")
    shutil.copy(folder / "image.png", folder / "mixednames" / "b\udcfe.png")
    (folder / "huge.png").write_bytes(_png_header_only(50_000, 50_000))
    (folder / "notes").mkdir()
    (folder / "notes" / "flight.txt").write_text("notes\n")
    (folder / "outdir").mkdir()
    os.mkfifo(folder / "fifo")
    _write_picture(folder / "four-three.png", (640, 480))
    _write_picture(folder / "small.png", (128, 72))
    _write_picture(folder / "speck.png", (5, 5))
    (folder / "bomb.yaml").write_text(BOMB)
    (folder / "deep.yaml").write_text("[" * 5000 + "]" * 5000 + "\n")
    (folder / "big.yaml").write_text("# padding\n" * 120_000)
    calibration = "kind: aerovis-calibration\nimage_size: [1280, 720]\n"
    (folder / "notcal.yaml").write_text("just: text\n")
    (folder / "nofocal.yaml").write_text(calibration)
    (folder / "infinite.yaml").write_text(calibration + "fx_px: .inf\nfy_px: 900\n")
    (folder / "badsource.yaml").write_text(calibration + "fx_px: 900\nfy_px: 900\nsource: [1]\n")
    (folder / "log.csv").write_text("t,distance_m\n0,2.0\n")
    (folder / "far.csv").write_text("t,distance_m\n0,2.0\n1,1e300\n")
    (folder / "tinyfocal.yaml").write_text(calibration + "fx_px: 1e-300\nfy_px: 900\n")
    (folder / "empty.csv").write_text("t,distance_m\n")
    (folder / "garbled.csv").write_text("t,distance_m\nsoon,far\n")
    (folder / "bad.jsonl").write_text('{"t": 0, "distance_m": 2}\n{oops\n')
    (folder / "broken-profile.yaml").write_text("name: broken\nformat: onnx\nmodel: x.onnx\n"
                                                "decoder: ssd\n")
    (folder / "uninstalled-profile.yaml").write_text(
        "name: uninstalled\nformat: tensorflow\nmodel: package:no_such_model_package/model.pb\n"
        "input_size: [300, 300]\ndecoder: ssd\nclasses: [background, person]\n"
        "source: pip install my-model\n")
    (folder / "calibrations").mkdir()
    (folder / "calibrations" / "camera-1280x720.yaml").write_text("kept: true\n")


@pytest.fixture(scope="module")
def work(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Path]:
    folder = tmp_path_factory.mktemp("bad-inputs")
    _prepare(folder)
    yield folder


@pytest.fixture(scope="module")
def busy_port() -> Iterator[int]:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as holder:
        holder.bind(("127.0.0.1", 0))
        yield holder.getsockname()[1]


def _snapshot(folder: Path) -> dict[Path, str]:
    """Content hash of every regular file (not the fifo, which would block a read)."""
    return {p: hashlib.sha256(p.read_bytes()).hexdigest()
            for p in folder.rglob("*") if p.is_file() and not p.is_symlink()}


def _assert_complete_lines(text: str, where: str) -> None:
    assert text == "" or text.endswith("\n"), f"{where} ends in a partial line"
    for line in text.splitlines():
        json.loads(line)


def _argv(case: Case, busy: int) -> list[str]:
    names = {"clip": "clip.mp4", "image": "image.png", "port": str(free_udp_port()),
             "busy_port": str(busy), "shared": str(REPO.parent / "shared")}
    return [token.format(**names) for token in shlex.split(case.argv)]


def _run(case: Case, argv: list[str], cli) -> tuple[int, str, str]:
    if case.stdout is None:
        result = cli(*argv)
        return result.code, result.stdout, result.stderr
    with open(case.stdout, "w") as stdout:
        process = subprocess.run([sys.executable, "-m", "aerovis", *argv], stdout=stdout,
                                 stderr=subprocess.PIPE, text=True, timeout=120,
                                 env={**os.environ, "NO_COLOR": "1"})
    return process.returncode, "", process.stderr


@pytest.mark.parametrize("case", CASES, ids=[c.id for c in CASES])
def test_bad_input(case: Case, work: Path, busy_port: int, cli, monkeypatch) -> None:
    if case.needs and not Path(case.needs.format(shared=REPO.parent / "shared")).exists():
        pytest.skip(f"{case.needs} is absent")
    monkeypatch.chdir(work)
    if case.yaml is not None:
        yolo = REPO.parent / "shared" / "models" / "yolo-fastest-1.1" / "yolo-fastest-1.1"
        (work / "x.yaml").write_text(case.yaml.replace("{yolo}", str(yolo)))
    before = _snapshot(work)
    try:
        code, stdout, stderr = _run(case, _argv(case, busy_port), cli)
        after = _snapshot(work)
    finally:
        (work / "x.yaml").unlink(missing_ok=True)
    assert "Traceback" not in stderr, stderr
    assert code == case.code, stderr
    lines = stderr.splitlines()
    if case.code == 0:
        warnings = [line for line in lines if line.startswith("aerovis: warning: ")]
        assert any(case.message in line for line in warnings), stderr
    else:
        assert len(lines) == 1, stderr
        assert lines[0].startswith("aerovis: error: ") and case.message in lines[0], stderr
    _assert_complete_lines(stdout, "stdout")
    if case.code != 0 and not case.partial:
        assert stdout == "", "a refused run wrote records"
    changed = [p for p, digest in before.items() if after.get(p) != digest]
    assert not changed, f"inputs changed: {changed}"
    created = set(after) - set(before)
    if case.code != 0 and not case.partial:
        assert not created, f"a refused run created {sorted(map(str, created))}"
    for new in created:
        assert new.suffix == ".jsonl", f"wrote {new}"
        _assert_complete_lines(new.read_text(), str(new))
        new.unlink()


def test_the_catalogue_covers_every_command() -> None:
    commands = {c.argv.split()[0] for c in CASES if not c.argv.startswith("-")}
    assert {"detect", "calibrate", "validate", "stages", "pipelines", "models"} <= commands
    assert len(CASES) >= 50
    assert len({c.id for c in CASES}) == len(CASES), "ids must be unique"
