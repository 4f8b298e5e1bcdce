"""Annotated output looked at as pictures: `detect --annotate` (MP4, image folder, live
stream), `aerovis annotate` from saved detections, and every bad output path.

The MP4 and the stream are decoded and compared with the decoded input: pixels that changed
must lie on the detections' boxes, circles and tags (or the banner and legend), and the
boxes' outlines must have changed. Both sides are lossy, so "changed" means by more than
compression noise, never bit for bit.
"""

from __future__ import annotations

import io
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import threading
from pathlib import Path
from typing import Any

import av
import cv2
import numpy as np
import pytest

from aerovis.annotate.colours import label_colour
from aerovis.annotate.overlay import Style, draw_record
from aerovis.sinks.background import BackgroundWorker

from conftest import (
    CLIP,
    IMAGES,
    frame_lines,
    load_sample_script,
    read_frames,
    read_jsonl,
    run_process,
)
from udp_tools import Receiver

#: A pixel counts as drawn when a channel moved by more than this between input and output.
CHANGED_LEVELS = 48


def _decode(path: Path | io.BytesIO, **kwargs: Any) -> list[np.ndarray]:
    with av.open(path, **kwargs) as container:
        return [f.to_ndarray(format="bgr24") for f in container.decode(video=0)]


def _changed(before: np.ndarray, after: np.ndarray) -> np.ndarray:
    diff = np.abs(before.astype(np.int16) - after.astype(np.int16)).max(axis=2)
    return diff > CHANGED_LEVELS


def _allowed_mask(shape: tuple[int, ...], regions: list[tuple[str, tuple[int, int, int, int]]],
                  margin: int) -> np.ndarray:
    mask = np.zeros(shape[:2], bool)
    for _, (x, y, w, h) in regions:
        mask[max(0, y - margin):y + h + margin, max(0, x - margin):x + w + margin] = True
    return mask


def _outline_changed_fraction(changed: np.ndarray, bbox: list[int], line_px: int) -> float:
    """Share of the box's outline band (its drawn line) that changed."""
    x, y, w, h = bbox
    band = np.zeros(changed.shape, bool)
    band[y:y + h, x:x + w] = True
    inner = max(1, line_px - 1)
    band[y + inner:y + h - inner, x + inner:x + w - inner] = False
    return float(changed[band].mean())


def assert_drawn_on_detections(before: np.ndarray, after: np.ndarray,
                               record: dict[str, Any]) -> None:
    """Drawn pixels lie on the record's boxes, tags, banner and legend, and almost none
    elsewhere; every box outline was drawn."""
    overlay = draw_record(before, record)
    changed = _changed(before, after)
    style = Style.for_shape(before.shape)
    for detection in record["detections"]:
        assert _outline_changed_fraction(changed, detection["bbox"], style.line_px) > 0.8
    outside = changed & ~_allowed_mask(before.shape, overlay.regions, margin=4)
    assert outside.mean() < 0.001, f"{outside.sum()} drawn pixels away from the detections"
    # The text and legend the regions allow are small next to the frame.
    text_area = sum(w * h for kind, (_, _, w, h) in overlay.regions
                    if kind in ("tag", "banner", "legend"))
    assert text_area < 0.06 * before.shape[0] * before.shape[1]


@pytest.fixture(scope="module")
def annotated_clip(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    folder = tmp_path_factory.mktemp("annotated")
    out, video = folder / "det.jsonl", folder / "clip.mp4"
    result = run_process("detect", CLIP, "--out", out, "--annotate", video)
    assert result.returncode == 0, result.stderr
    return out, video


def test_annotated_mp4_has_every_frame_at_the_input_size_and_rate(annotated_clip) -> None:
    records_path, video = annotated_clip
    records = read_frames(records_path)
    with av.open(str(video)) as container, av.open(str(CLIP)) as source:
        stream, original = container.streams.video[0], source.streams.video[0]
        assert stream.codec_context.name == "h264"
        assert (stream.width, stream.height) == (original.width, original.height)
        assert stream.average_rate == original.average_rate
        assert sum(1 for _ in container.decode(video=0)) == len(records)


def test_drawn_pixels_lie_on_each_detection_and_nowhere_else(annotated_clip) -> None:
    records_path, video = annotated_clip
    records = read_frames(records_path)
    annotated, original = _decode(str(video)), _decode(str(CLIP))
    assert len(annotated) == len(records) == len(original)
    with_detections = [i for i, r in enumerate(records) if r["detections"]]
    without = [i for i, r in enumerate(records) if not r["detections"]]
    assert with_detections and without
    for i in with_detections[::12] + without[::12]:
        assert_drawn_on_detections(original[i], annotated[i], records[i])


def test_json_lines_are_the_same_with_and_without_annotate(annotated_clip, cli) -> None:
    records_path, _ = annotated_clip
    assert read_jsonl(records_path) == cli("detect", CLIP, "-q").records


def test_annotate_scale_shrinks_the_video(cli, tmp_path: Path) -> None:
    video = tmp_path / "small.mp4"
    result = cli("detect", CLIP, "--max-frames", "5", "--annotate", video,
                 "--annotate-scale", "0.5", "-q")
    assert result.code == 0, result.stderr
    frames = _decode(str(video))
    assert len(frames) == 5 and frames[0].shape == (360, 640, 3)


def test_stride_keeps_the_flight_pace(cli, tmp_path: Path) -> None:
    video = tmp_path / "stride.mp4"
    assert cli("detect", CLIP, "--stride", "3", "--annotate", video, "-q").code == 0
    with av.open(str(video)) as container:
        stream = container.streams.video[0]
        frames = list(container.decode(video=0))
        assert len(frames) == 50
        duration = float((frames[-1].pts - frames[0].pts) * stream.time_base)
    assert duration == pytest.approx(147 / 30, abs=0.05)  # frames 0..147 at 30 frames/s


def test_images_are_annotated_into_a_folder_under_their_names(cli, tmp_path: Path) -> None:
    out, folder = tmp_path / "det.jsonl", tmp_path / "annotated"
    result = cli("detect", IMAGES, "--out", out, "--annotate", folder, "-q")
    assert result.code == 0, result.stderr
    inputs = sorted(p.name for p in IMAGES.iterdir() if p.suffix == ".png")
    assert sorted(p.name for p in folder.iterdir()) == inputs
    for record in read_jsonl(out):
        before = cv2.imread(record["source"])
        after = cv2.imread(str(folder / Path(record["source"]).name))
        assert after.shape == before.shape
        overlay = draw_record(before, record)
        changed = np.abs(before.astype(int) - after.astype(int)).max(axis=2) > 0
        # PNG is lossless: outside the drawn regions not one pixel changed.
        assert not (changed & ~_allowed_mask(before.shape, overlay.regions, margin=1)).any()
        for detection in record["detections"]:
            style = Style.for_shape(before.shape)
            assert _outline_changed_fraction(changed, detection["bbox"], style.line_px) > 0.95


def test_annotate_command_draws_saved_detections_like_detect(annotated_clip, cli,
                                                              tmp_path: Path) -> None:
    records_path, video = annotated_clip
    again = tmp_path / "again.mp4"
    result = cli("annotate", CLIP, records_path, "-o", again)
    assert result.code == 0, result.stderr
    assert "150 frames drawn (120 with detections)" in result.stderr
    first, second = _decode(str(video)), _decode(str(again))
    assert len(first) == len(second)
    for a, b in zip(first[::15], second[::15], strict=True):
        assert np.abs(a.astype(int) - b.astype(int)).mean() < 1.0


def test_annotate_command_writes_only_frames_with_records(cli, tmp_path: Path) -> None:
    records_path, video = tmp_path / "det.jsonl", tmp_path / "sel.mp4"
    assert cli("detect", CLIP, "--start", "20", "--stride", "10", "--out", records_path,
               "-q").code == 0
    # The record's source written another way (an absolute path) still matches.
    assert cli("annotate", CLIP.resolve(), records_path, "-o", video, "-q").code == 0
    records = read_frames(records_path)
    annotated, original = _decode(str(video)), _decode(str(CLIP))
    assert len(annotated) == len(records) == 13
    for frame, record in zip(annotated, records, strict=True):
        assert_drawn_on_detections(original[record["frame"]], frame, record)


def test_annotate_command_on_images_and_one_image_of_a_folder_run(cli, tmp_path: Path) -> None:
    records_path = tmp_path / "det.jsonl"
    assert cli("detect", IMAGES, "--out", records_path, "-q").code == 0
    one = sorted(IMAGES.glob("*.png"))[1]
    result = cli("annotate", one, records_path, "-o", tmp_path / "one")
    assert result.code == 0, result.stderr
    assert [p.name for p in (tmp_path / "one").iterdir()] == [one.name]
    assert "other source(s)" in result.stderr


def test_live_annotated_stream_decodes_on_loopback() -> None:
    receiver = Receiver()
    receiver._socket.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 8 << 20)
    try:
        result = run_process("detect", CLIP, "--max-frames", "60",
                             "--annotate", f"udp://127.0.0.1:{receiver.port}")
    finally:
        receiver.close()
    assert result.returncode == 0, result.stderr
    line = next(s for s in result.stderr.splitlines() if "annotated stream" in s)
    sent = int(line.split(": ")[2].split(" frame")[0])
    dropped = int(line.split(", ")[1].split(" dropped")[0])
    assert sent + dropped == 60 and sent > 0
    data = b"".join(receiver.datagrams)
    assert all(len(d) % 188 == 0 for d in receiver.datagrams)  # whole MPEG-TS packets
    frames = _decode(io.BytesIO(data), format="mpegts")
    assert len(frames) >= sent - 2  # loopback may lose a datagram at a burst, rarely
    assert frames[0].shape == (720, 1280, 3)
    # The banner darkened the top-left corner of every frame the player shows.
    original = _decode(str(CLIP))[0]
    assert np.median(frames[-1][0:3, 2:60]) < 0.6 * np.median(original[0:3, 2:60])


def test_latest_hand_over_drops_and_counts_instead_of_waiting() -> None:
    handled: list[int] = []
    blocker = threading.Event()

    def slow(item: int) -> None:
        blocker.wait(5)
        handled.append(item)

    worker: BackgroundWorker[int] = BackgroundWorker(slow, policy="latest")
    for item in range(50):
        worker.submit(item)  # never waits for the busy handler
    blocker.set()
    worker.close()
    assert worker.dropped + len(handled) == 50
    assert worker.dropped >= 47 and handled[-1] == 49  # the newest frame is the one shown


def test_a_worker_error_reaches_the_caller() -> None:
    def broken(item: int) -> None:
        raise OSError(28, "No space left on device")

    worker: BackgroundWorker[int] = BackgroundWorker(broken, policy="wait", depth=1)
    with pytest.raises(OSError):
        for item in range(100):
            worker.submit(item)
    worker.close()


def test_overlays_show_every_field_and_scale_with_the_frame() -> None:
    record = {"source": "a.mp4", "frame": 7, "t": 0.25, "proceed": True, "dropped": 2,
              "detections": [{"label": "person", "bbox": [100, 120, 60, 120],
                              "center": [130.0, 180.0], "area_px": 7200.0, "confidence": 0.87,
                              "track_id": 3, "speed_mps": 1.5,
                              "area_m2": 0.5, "width_m": 0.5, "height_m": 1.0,
                              "passable": False}]}
    small = draw_record(np.zeros((360, 640, 3), np.uint8), record)
    big_record = json.loads(json.dumps(record))
    big_record["detections"][0]["bbox"] = [300, 360, 180, 360]
    big = draw_record(np.zeros((1080, 1920, 3), np.uint8), big_record)

    def tag_height(overlay) -> int:
        return next(rect[3] for kind, rect in overlay.regions if kind == "tag")

    # The 1080-line tag also lists the extra field; per line it is about three times taller.
    assert 3 * 0.75 < (tag_height(big) / 3) / (tag_height(small) / 2) < 3 * 1.25
    kinds = [kind for kind, _ in big.regions]
    assert kinds.count("banner") == kinds.count("legend") == kinds.count("tag") == 1
    # The not-passable line is drawn in red under the tag's first line.
    _, (x, y, w, h) = next(r for r in big.regions if r[0] == "tag")
    assert (big.image[y:y + h, x:x + w] == (40, 40, 200)).all(axis=2).any()


def test_label_colours_are_the_same_in_every_process() -> None:
    code = ("from aerovis.annotate.colours import label_colour;"
            "print(label_colour('crate'), label_colour('obstacle'))")
    outputs = {subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                              env={**os.environ, "PYTHONHASHSEED": seed}).stdout
               for seed in ("1", "2", "3")}
    assert outputs == {f"{label_colour('crate')} {label_colour('obstacle')}\n"}
    assert label_colour("crate") != label_colour("crates")


# ---- bad input: one line, the documented exit code, no traceback -------------------------


def _one_line_error(result, code: int, words: str) -> None:
    assert result.code == code, result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("aerovis: error: "), result.stderr
    assert "Traceback" not in result.stderr
    assert words in lines[0], lines[0]


def test_a_folder_for_a_video_is_refused(cli, tmp_path: Path) -> None:
    _one_line_error(cli("detect", CLIP, "--annotate", tmp_path), 2, "is a folder")


def test_an_mp4_for_images_is_refused(cli, tmp_path: Path) -> None:
    _one_line_error(cli("detect", IMAGES, "--annotate", tmp_path / "x.mp4"), 2, "names a video")


def test_an_unwritable_annotate_path_exits_3(cli, tmp_path: Path) -> None:
    _one_line_error(cli("detect", CLIP, "--annotate", tmp_path / "no" / "such" / "x.mp4"), 3,
                    "cannot write annotated video")
    blocker = tmp_path / "file.txt"
    blocker.write_text("x")
    _one_line_error(cli("detect", IMAGES, "--annotate", blocker), 3, "is a file")
    _one_line_error(cli("detect", IMAGES, "--annotate", blocker / "sub"), 3, "cannot create")


def test_a_malformed_udp_address_is_refused(cli) -> None:
    _one_line_error(cli("detect", CLIP, "--annotate", "udp://localhost"), 2,
                    "malformed --annotate")
    _one_line_error(cli("detect", CLIP, "--annotate", "udp://127.0.0.1:99999"), 2,
                    "malformed --annotate")


def test_an_output_naming_an_input_is_refused_and_the_input_kept(cli, tmp_path: Path) -> None:
    clip = tmp_path / "clip.mp4"
    shutil.copy(CLIP, clip)
    before = clip.read_bytes()
    _one_line_error(cli("detect", clip, "--annotate", clip), 2, "is one of the inputs")
    images = tmp_path / "images"
    shutil.copytree(IMAGES, images)
    _one_line_error(cli("detect", images, "--annotate", images), 2, "is one of the inputs")
    records = tmp_path / "det.jsonl"
    assert cli("detect", IMAGES, "--out", records, "-q").code == 0
    _one_line_error(cli("annotate", IMAGES, records, "-o", records), 2, "is one of the inputs")
    assert clip.read_bytes() == before


def test_one_mp4_for_two_videos_is_refused(cli, tmp_path: Path) -> None:
    _one_line_error(cli("detect", CLIP, CLIP, "--annotate", tmp_path / "x.mp4"), 2,
                    "one MP4 holds one video")


def test_an_out_of_range_scale_is_refused(cli, tmp_path: Path) -> None:
    _one_line_error(cli("detect", CLIP, "--annotate", tmp_path / "x.mp4",
                        "--annotate-scale", "2"), 2, "--annotate-scale 2.0 is outside (0, 1]")
    records = tmp_path / "det.jsonl"
    assert cli("detect", CLIP, "--max-frames", "2", "--out", records, "-q").code == 0
    _one_line_error(cli("annotate", CLIP, records, "-o", tmp_path / "y.mp4", "--scale", "0"),
                    2, "--scale 0.0 is outside (0, 1]")


def test_detections_for_another_input_are_refused(cli, tmp_path: Path) -> None:
    records = tmp_path / "images.jsonl"
    assert cli("detect", IMAGES, "--out", records, "-q").code == 0
    _one_line_error(cli("annotate", CLIP, records, "-o", tmp_path / "x.mp4"), 2,
                    "no record for a frame")
    # Same file name, other pictures: the boxes do not fit the frames.
    small = tmp_path / "small"
    small.mkdir()
    for path in IMAGES.glob("*.png"):
        cv2.imwrite(str(small / path.name), cv2.resize(cv2.imread(str(path)), (320, 180)))
    _one_line_error(cli("annotate", small, records, "-o", tmp_path / "out"), 2,
                    "lies outside the 320x180 frame")
    # Records of frames the video does not have.
    clip_records = tmp_path / "clip.jsonl"
    lines = [json.dumps({"source": str(CLIP), "frame": f, "t": None, "detections": []})
             for f in (3, 400)]
    clip_records.write_text("\n".join(lines) + "\n")
    _one_line_error(cli("annotate", CLIP, clip_records, "-o", tmp_path / "y.mp4"), 2,
                    "does not have (first: frame 400)")


def test_empty_or_broken_detections_files_exit_3(cli, tmp_path: Path) -> None:
    empty = tmp_path / "empty.jsonl"
    empty.write_text("")
    _one_line_error(cli("annotate", CLIP, empty, "-o", tmp_path / "x.mp4"), 3, "no records")
    broken = tmp_path / "broken.jsonl"
    broken.write_text('{"source": "a", "frame": 0, "t": null, "detections": []}\n{"sour')
    _one_line_error(cli("annotate", CLIP, broken, "-o", tmp_path / "x.mp4"), 3,
                    "broken.jsonl:2: not a JSON line")
    _one_line_error(cli("annotate", CLIP, tmp_path / "none.jsonl", "-o", tmp_path / "x.mp4"), 3,
                    "no such detections file")


def test_ctrl_c_leaves_a_complete_mp4_with_every_recorded_frame(tmp_path: Path) -> None:
    video = tmp_path / "cut.mp4"
    process = subprocess.Popen(
        [sys.executable, "-m", "aerovis", "detect", str(CLIP), "--pipeline",
         str(Path(__file__).parent / "slow.yaml"), "--annotate", str(video)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        env={**os.environ, "NO_COLOR": "1"},
    )
    assert process.stdout is not None and process.stderr is not None
    first = process.stdout.readline()
    process.send_signal(signal.SIGINT)
    rest = process.stdout.read()
    stderr = process.stderr.read()
    process.wait(timeout=60)
    assert process.returncode == 130, stderr
    records = [json.loads(line) for line in [first, *rest.splitlines()]]
    assert 1 <= len(records) < 150
    assert len(_decode(str(video))) == len(records)
    assert [p.name for p in tmp_path.iterdir()] == ["cut.mp4"]  # no partial file left
    assert "Traceback" not in stderr


def test_aerovis_itself_receives_the_annotated_stream_live(tmp_path: Path) -> None:
    """A real FFmpeg receiver with the low-delay flags a player uses (aerovis's own udp://
    input) opens the stream while it is sent, and sees the annotated frames."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    receiver = subprocess.Popen(
        [sys.executable, "-m", "aerovis", "detect", f"udp://127.0.0.1:{port}", "--format",
         "mpegts", "--live", "every", "--max-frames", "10", "--timeout", "30"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        env={**os.environ, "NO_COLOR": "1"})
    assert receiver.stderr is not None
    assert "waiting for" in receiver.stderr.readline()
    # From frame 6 on the obstacle is in view (frames 0-5 are empty), so the first frames
    # received all hold it.
    sender = run_process("detect", CLIP, "--start", "6", "--max-frames", "90",
                         "--annotate", f"udp://127.0.0.1:{port}", "-q")
    stdout, stderr = receiver.communicate(timeout=60)
    assert sender.returncode == 0, sender.stderr
    assert receiver.returncode == 0, stderr
    records = frame_lines(stdout)
    assert len(records) == 10
    # The red obstacle is still found in the annotated frames the stream carried.
    assert sum(bool(r["detections"]) for r in records) >= 7


def test_a_live_input_is_recorded_into_an_annotated_mp4(tmp_path: Path) -> None:
    sender_script = load_sample_script("udp_send")
    frames = sender_script.read_frames(CLIP)[:60]
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    video = tmp_path / "live.mp4"
    process = subprocess.Popen(
        [sys.executable, "-m", "aerovis", "detect", f"udp://127.0.0.1:{port}", "--live", "every",
         "--max-frames", "20", "--timeout", "30", "--annotate", str(video)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        env={**os.environ, "NO_COLOR": "1"})
    assert process.stderr is not None
    assert "waiting for" in process.stderr.readline()
    sender = threading.Thread(target=sender_script.send,
                              args=(frames, f"udp://127.0.0.1:{port}"), daemon=True)
    sender.start()
    stdout, stderr = process.communicate(timeout=60)
    sender.join(timeout=30)
    assert process.returncode == 0, stderr
    records = frame_lines(stdout)
    decoded = _decode(str(video))
    assert len(decoded) == len(records) == 20
    assert decoded[0].shape == (720, 1280, 3)


def test_a_truncated_video_still_gives_a_complete_mp4(cli, tmp_path: Path) -> None:
    cut = tmp_path / "cut.mp4"
    data = CLIP.read_bytes()
    cut.write_bytes(data[: len(data) // 2])
    out, video = tmp_path / "cut.jsonl", tmp_path / "seen.mp4"
    result = cli("detect", cut, "--out", out, "--annotate", video)
    assert result.code == 3 and "truncated" in result.stderr
    records = read_frames(out)
    assert 10 < len(records) < 150
    assert len(_decode(str(video))) == len(records)


def test_a_refused_annotate_target_leaves_the_out_file_alone(cli, tmp_path: Path) -> None:
    out = tmp_path / "det.jsonl"
    out.write_text("kept\n")
    result = cli("detect", CLIP, "--out", out, "--annotate", tmp_path)
    assert result.code == 2 and out.read_text() == "kept\n"
    result = cli("detect", CLIP, "--out", tmp_path / "no" / "det.jsonl",
                 "--annotate", tmp_path / "a.mp4")
    # (--out's own exit code is another test's business)
    assert result.code != 0 and list(tmp_path.iterdir()) == [out]  # no partial MP4 left


def test_a_stream_that_cannot_send_is_reported_and_detection_goes_on() -> None:
    from aerovis.errors import OutputError
    from aerovis.frame import Frame
    from aerovis.sinks.annotated_stream import AnnotatedStreamSink

    messages: list[str] = []
    sink = AnnotatedStreamSink("udp://127.0.0.1:9", report=messages.append)

    def unreachable(packets) -> None:  # what a dead route looks like to the muxer
        raise OutputError("cannot write udp://127.0.0.1:9: Network is unreachable")

    sink._encoder._mux = unreachable  # type: ignore[method-assign]
    image = cv2.imread(str(sorted(IMAGES.glob("*.png"))[0]))
    for index in range(5):
        sink.write_frame(Frame("cam", index, None, image), {"frame": index, "detections": []})
    sink.close()  # no exception: the failures are counted, not raised
    assert sink.send_failures + sink.dropped == 5 and sink.send_failures >= 1
    assert any("sending failed" in m and "unreachable" in m for m in messages)


def test_an_annotated_stream_nobody_may_receive_is_reported_not_fatal(cli) -> None:
    """A broadcast address without SO_BROADCAST refuses every packet, the muxer's last ones at
    close too: the run ends normally and says so (it raised an internal error at close)."""
    result = cli("detect", CLIP, "--max-frames", "10", "--annotate",
                 "udp://255.255.255.255:5600", "--out", os.devnull)
    assert result.code == 0, result.stderr
    assert "sending failed for" in result.stderr and "Traceback" not in result.stderr
    assert "10 frames" in result.stderr.splitlines()[-1]
