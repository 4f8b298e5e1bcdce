"""Fuzzing with hypothesis: random pipeline documents, damaged media, random datagrams.

What must hold whatever the input: no internal error (exit 1), no traceback, only complete
JSON lines on stdout, and an end in bounded time (a per-case timeout turns a hang into a
failure instead of a stuck suite). The CI run is small and derandomised, so it is the same
on every run; `python benchmarks/fuzz_long.py` runs the same tests with many more, random
examples. `AEROVIS_FUZZ_SCALE` multiplies the examples, `AEROVIS_FUZZ_RANDOM=1` draws new ones.
"""

from __future__ import annotations

import io
import json
import os
import signal
import socket
import subprocess
import sys
import time
import typing
from collections.abc import Iterator
from contextlib import contextmanager, redirect_stderr, redirect_stdout
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from aerovis.cli.app import main
from aerovis.pipeline.located_yaml import parse_located
from aerovis.stages import REGISTRY

from conftest import CLIP, PIPELINES
from udp_tools import free_udp_port

SCALE = float(os.environ.get("AEROVIS_FUZZ_SCALE", "1"))
#: A case that takes longer than this is a hang (the media are a few kB, 20 frames).
CASE_TIMEOUT_S = 60.0
#: libjpeg prints these itself, on the process's stderr, for damaged JPEG data it still
#: decodes; aerovis cannot intercept them (see the README's known limitations).
LIBJPEG_NOISE = ("Corrupt JPEG data", "Premature end of JPEG file")


def budget(examples: int) -> settings:
    """Hypothesis settings for `examples` cases (times AEROVIS_FUZZ_SCALE)."""
    return settings(
        max_examples=max(1, int(examples * SCALE)),
        derandomize=os.environ.get("AEROVIS_FUZZ_RANDOM") != "1",
        deadline=None,  # no timing assertions; CASE_TIMEOUT_S catches hangs
        database=None,
        suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                               HealthCheck.function_scoped_fixture],
        print_blob=True,
    )


class Hang(BaseException):
    """Raised in the main thread when a case outlives CASE_TIMEOUT_S (BaseException, so that
    the CLI's own error handling cannot swallow it)."""


@contextmanager
def time_limit(seconds: float) -> Iterator[None]:
    def expire(signum: int, frame: Any) -> None:
        raise Hang(f"no result after {seconds} s")

    previous = signal.signal(signal.SIGALRM, expire)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


def run_in_process(*args: str | Path) -> tuple[int, str, str]:
    """`aerovis ARGS` in this process, under the hang guard: (exit code, stdout, stderr)."""
    out, err = io.StringIO(), io.StringIO()
    code = 0
    with redirect_stdout(out), redirect_stderr(err), time_limit(CASE_TIMEOUT_S):
        try:
            main([str(a) for a in args])
        except SystemExit as exit_:
            code = int(exit_.code or 0)
    return code, out.getvalue(), err.getvalue()


def assert_sound(code: int, stdout: str, stderr: str, allowed: set[int]) -> None:
    """The invariants of any run: an allowed exit code, no traceback, complete lines, and
    an error reported on stderr's last line by aerovis itself."""
    assert "Traceback" not in stderr, stderr
    assert code in allowed, f"exit {code}: {stderr}"
    assert stdout == "" or stdout.endswith("\n"), "stdout ends in a partial line"
    for line in stdout.splitlines():
        json.loads(line)
    if code != 0:
        assert stderr.splitlines()[-1].startswith("aerovis: error: "), stderr


# --- random pipeline documents -------------------------------------------------------------

SCALARS = st.one_of(
    st.none(), st.booleans(), st.integers(-10, 300), st.integers(-2**63, 2**63),
    st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=12),
    st.sampled_from(["erode", "dilate", "largest", "all", "gaussian", "edges", "mask",
                     "window", "person", "3x3", "ssdlite-person", "missing.onnx"]),
)
VALUES = st.recursive(
    SCALARS,
    lambda inner: st.one_of(st.lists(inner, max_size=4),
                            st.dictionaries(st.text(max_size=8), inner, max_size=4)),
    max_leaves=16,
)


@st.composite
def stage_items(draw: st.DrawFn) -> Any:
    """A stage as a pipeline would name it: mostly a registered name with some of its own
    parameters (and sometimes a stranger's), with values of any shape."""
    name = draw(st.one_of(st.sampled_from(sorted(REGISTRY)), st.text(max_size=10)))
    if draw(st.integers(0, 9)) == 0:
        return name
    fields = list(REGISTRY[name].Params.model_fields) if name in REGISTRY else []
    keys = st.sampled_from(fields) if fields else st.text(max_size=8)
    params = draw(st.dictionaries(st.one_of(keys, st.text(max_size=6)), VALUES, max_size=4))
    return {name: params}


PLAUSIBLE = st.one_of(
    st.integers(-3, 12), st.integers(0, 100_000), st.floats(-1, 2), st.floats(0, 1e6),
    st.sampled_from([0, 1, 0.0, 1e-9, 1e9, True, False, None, [], {}, "", "all", "edges"]),
)


def _shipped_documents() -> list[dict[str, Any]]:
    documents = []
    for path in sorted(PIPELINES.glob("*.yaml")):
        document = parse_located(path.read_text(), path.name).value  # keeps `on:` a key
        if not any("dnn_detect" in item for item in document["stages"] if isinstance(item, dict)):
            documents.append(document)  # networks take long to load; their fuzz is elsewhere
    return documents


def _like(field: Any) -> st.SearchStrategy[Any]:
    """Values of the field's type, often extreme: most pass validation and reach the
    stages."""
    if typing.get_origin(field.annotation) is typing.Literal:
        return st.sampled_from(typing.get_args(field.annotation))
    default = field.default
    if isinstance(default, bool):
        return st.booleans()
    if isinstance(default, int):
        return st.one_of(st.integers(-3, 40), st.integers(0, 100_000))
    if isinstance(default, float):
        return st.one_of(st.floats(-1, 2), st.floats(0, 1e6), st.just(0.0), st.just(1e-12))
    return PLAUSIBLE


@st.composite
def tweaked_shipped(draw: st.DrawFn) -> dict[str, Any]:
    """A shipped pipeline with a few parameters set to odd but plausible values: most of
    these validate, so the stages run on them."""
    document = json.loads(json.dumps(draw(st.sampled_from(_shipped_documents()))))
    stages = document["stages"]
    for _ in range(draw(st.integers(1, 3))):
        index = draw(st.integers(0, len(stages) - 1))
        item = stages[index]
        name = item if isinstance(item, str) else next(iter(item))
        params = {} if isinstance(item, str) else dict(item[name] or {})
        fields = sorted(REGISTRY[name].Params.model_fields)
        if not fields:
            continue
        key = draw(st.sampled_from(fields))
        field = REGISTRY[name].Params.model_fields[key]
        params[key] = draw(st.one_of(_like(field), PLAUSIBLE) if draw(st.booleans())
                           else _like(field))
        stages[index] = {name: params}
    return document


DOCUMENTS = st.one_of(
    VALUES,
    tweaked_shipped(),
    tweaked_shipped(),
    st.fixed_dictionaries(
        {"version": st.one_of(st.just(1), VALUES),
         "stages": st.lists(stage_items(), max_size=7)},
        optional={"name": VALUES, "description": VALUES, "steps": VALUES},
    ),
)


@pytest.fixture(scope="module")
def fuzz_files(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A small picture, a calibration for it, and the media the mutations start from."""
    folder = tmp_path_factory.mktemp("fuzz")
    picture = np.full((72, 128, 3), 170, np.uint8)
    cv2.rectangle(picture, (10, 10), (40, 40), (20, 20, 220), -1)
    cv2.rectangle(picture, (70, 20), (110, 60), (30, 30, 30), -1)
    cv2.imwrite(str(folder / "tiny.png"), picture)
    (folder / "cal.yaml").write_text("kind: aerovis-calibration\nimage_size: [128, 72]\n"
                                     "fx_px: 90\nfy_px: 90\n")
    _write_media(folder)
    return folder


@budget(300)
@given(document=DOCUMENTS, calibrated=st.booleans())
def test_random_pipeline_documents_never_crash(fuzz_files: Path, document: Any,
                                               calibrated: bool) -> None:
    path = fuzz_files / "random.yaml"
    path.write_text(yaml.safe_dump(document, allow_unicode=True))
    extra = ["-c", fuzz_files / "cal.yaml", "--distance", "2"] if calibrated else []
    code, stdout, stderr = run_in_process("detect", fuzz_files / "tiny.png", "-p", path,
                                          "-q", *extra)
    event(f"exit {code}")
    assert_sound(code, stdout, stderr, {0, 2, 3})
    if code != 0:
        assert len(stderr.splitlines()) == 1, stderr


# --- damaged media ----------------------------------------------------------------------

def _frames() -> list[np.ndarray]:
    """20 small frames of the sample clip (every third of its first 60)."""
    capture = cv2.VideoCapture(str(CLIP))
    frames = []
    for index in range(60):
        ok, frame = capture.read()
        if not ok:
            break
        if index % 3 == 0:
            frames.append(cv2.resize(frame, (320, 180), interpolation=cv2.INTER_AREA))
    capture.release()
    return frames


def _write_media(folder: Path) -> None:
    import av

    frames = _frames()
    for name, container_format, options in (("clip.mp4", "mp4", {"movflags": "faststart"}),
                                            ("clip.ts", "mpegts", {})):
        container = av.open(str(folder / name), "w", format=container_format, options=options)
        stream = container.add_stream("libx264", rate=10)
        stream.width, stream.height, stream.pix_fmt = 320, 180, "yuv420p"
        stream.options = {"preset": "ultrafast", "g": "5"}
        for frame in frames:
            for packet in stream.encode(av.VideoFrame.from_ndarray(frame, format="bgr24")):
                container.mux(packet)
        for packet in stream.encode():
            container.mux(packet)
        container.close()
    cv2.imwrite(str(folder / "frame.jpg"), frames[5], [cv2.IMWRITE_JPEG_QUALITY, 80])


@st.composite
def mutations(draw: st.DrawFn) -> list[tuple[Any, ...]]:
    """Edits to a file's bytes: set, overwrite, delete, duplicate, truncate; positions are
    fractions of the length, drawn often from the first 2 %, where the headers are."""
    where = st.one_of(st.floats(0, 0.02), st.floats(0, 1))
    op = st.one_of(
        st.tuples(st.just("set"), where, st.integers(0, 255)),
        st.tuples(st.just("fill"), where, st.binary(min_size=1, max_size=64)),
        st.tuples(st.just("delete"), where, st.integers(1, 4096)),
        st.tuples(st.just("copy"), where, where, st.integers(1, 4096)),
        st.tuples(st.just("truncate"), where),
    )
    return draw(st.lists(op, min_size=1, max_size=8))


def mutate(data: bytes, edits: list[tuple[Any, ...]]) -> bytes:
    out = bytearray(data)
    for kind, *args in edits:
        at = min(int(args[0] * len(out)), max(len(out) - 1, 0))
        if kind == "set" and out:
            out[at] = args[1]
        elif kind == "fill":
            out[at:at + len(args[1])] = args[1]
        elif kind == "delete":
            del out[at:at + args[1]]
        elif kind == "copy":
            start = int(args[1] * len(out))
            out[at:at] = out[start:start + args[2]]
        elif kind == "truncate":
            del out[at:]
    return bytes(out)


def _run_damaged(folder: Path, name: str, edits: list[tuple[Any, ...]]) -> None:
    original = (folder / name).read_bytes()
    damaged = folder / f"damaged{Path(name).suffix}"
    damaged.write_bytes(mutate(original, edits))
    if os.environ.get("AEROVIS_FUZZ_PROCESS") == "1":  # the long run: real processes
        try:
            result = subprocess.run([sys.executable, "-m", "aerovis", "detect", str(damaged),
                                     "-q"], capture_output=True, text=True,
                                    timeout=CASE_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            pytest.fail(f"{name}: no result after {CASE_TIMEOUT_S} s with edits {edits}")
        assert_sound(result.returncode, result.stdout, result.stderr, {0, 3})
        foreign = [line for line in result.stderr.splitlines()
                   if not line.startswith("aerovis: ") and not line.startswith(LIBJPEG_NOISE)]
        assert not foreign, result.stderr
        return
    code, stdout, stderr = run_in_process("detect", damaged, "-q")
    event(f"exit {code}")
    assert_sound(code, stdout, stderr, {0, 3})


@budget(80)
@given(edits=mutations())
def test_damaged_mp4(fuzz_files: Path, edits: list[tuple[Any, ...]]) -> None:
    _run_damaged(fuzz_files, "clip.mp4", edits)


@budget(80)
@given(edits=mutations())
def test_damaged_mpeg_ts(fuzz_files: Path, edits: list[tuple[Any, ...]]) -> None:
    _run_damaged(fuzz_files, "clip.ts", edits)


@budget(80)
@given(edits=mutations())
def test_damaged_jpeg(fuzz_files: Path, edits: list[tuple[Any, ...]]) -> None:
    _run_damaged(fuzz_files, "frame.jpg", edits)


@budget(80)
@given(name=st.sampled_from(sorted(p.name for p in PIPELINES.glob("*.yaml"))),
       edits=mutations())
def test_damaged_shipped_pipelines(fuzz_files: Path, name: str,
                                   edits: list[tuple[Any, ...]]) -> None:
    path = fuzz_files / "damaged.yaml"
    path.write_bytes(mutate((PIPELINES / name).read_bytes(), edits))
    code, _, stderr = run_in_process("validate", path)
    assert_sound(code, "", stderr, {0, 2})


# --- random datagrams at a listening port --------------------------------------------------

def _listening(port: int) -> bool:
    """Whether a UDP socket is bound to `port` on this machine (Linux's /proc/net/udp)."""
    needle = f":{port:04X} "
    for table in ("/proc/net/udp", "/proc/net/udp6"):
        try:
            if needle in Path(table).read_text():
                return True
        except OSError:
            continue
    return False


def _ts_packets(payload: bytes) -> bytes:
    """Seven 188-byte MPEG-TS packets (sync byte 0x47) filled with `payload`."""
    body = (payload * (187 // max(len(payload), 1) + 1))[:187] if payload else bytes(187)
    return (b"\x47" + body) * 7


DATAGRAMS = st.lists(
    st.one_of(st.binary(min_size=1, max_size=1500), st.binary(max_size=187).map(_ts_packets)),
    min_size=1, max_size=30,
)


@budget(3)
@given(datagrams=DATAGRAMS, stream_format=st.sampled_from(["auto", "mpegts", "h264"]))
def test_random_datagrams_at_a_listening_port(datagrams: list[bytes],
                                              stream_format: str) -> None:
    port = free_udp_port()
    process = subprocess.Popen(
        [sys.executable, "-m", "aerovis", "detect", f"udp://127.0.0.1:{port}", "--timeout", "1",
         "--format", stream_format, "-q"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        env={**os.environ, "NO_COLOR": "1"},
    )
    try:
        ready = time.monotonic() + 20
        while not _listening(port) and time.monotonic() < ready and process.poll() is None:
            time.sleep(0.05)
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sender:
            until = time.monotonic() + 1.5
            index = 0
            while time.monotonic() < until and process.poll() is None:
                sender.sendto(datagrams[index % len(datagrams)], ("127.0.0.1", port))
                index += 1
                time.sleep(0.002)
        stdout, stderr = process.communicate(timeout=CASE_TIMEOUT_S)
    except subprocess.TimeoutExpired:
        process.kill()
        process.communicate()
        pytest.fail(f"no end {CASE_TIMEOUT_S} s after the datagrams stopped")
    assert_sound(process.returncode, stdout, stderr, {0, 4})

