"""YOLOX-Nano through OpenCV and onnxruntime, letterbox resizing, and slicing for small people:
the decoder on models the tests build, the real model on the real photos in ../shared."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest
from test_person import _onnx_constant_model

from aerovis.detectors.decoders import Candidate, decode_yolox
from aerovis.detectors.net import OnnxRuntimeNetwork, OpenCvNetwork, load_net
from aerovis.detectors.preprocess import prepare
from aerovis.detectors.profile import load_profile
from aerovis.detectors.scoring import Tally, TruthImage, load_truth, score_image
from aerovis.detectors.slicing import Found, Rect, is_cut, merge, side_for_person, sized_slices
from aerovis.errors import PipelineError
from aerovis.frame import Frame
from aerovis.pipeline.loader import load_pipeline_text
from aerovis.pipeline.runtime import PipelineRunner

from conftest import PIPELINES, REPO

SHARED = REPO.parent / "shared"
YOLOX_DIR = SHARED / "models" / "yolox-nano"
PEOPLE = SHARED / "photos" / "people"
PERSON_JPG = SHARED / "photos" / "person.jpg"
needs_yolox = pytest.mark.skipif(not (YOLOX_DIR / "yolox_nano.onnx").is_file(),
                                 reason=f"{YOLOX_DIR} is absent")
needs_people = pytest.mark.skipif(not (PEOPLE / "truth.jsonl").is_file(),
                                  reason=f"{PEOPLE} is absent")


@pytest.fixture
def yolox_on_path(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    """The shared YOLOX-Nano copy on the model search path; an empty user cache."""
    monkeypatch.setenv("AEROVIS_MODELS", str(YOLOX_DIR))
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))


def _runner(stage_yaml: str, base_dir: Path = REPO) -> PipelineRunner:
    return PipelineRunner(load_pipeline_text(f"version: 1\nstages:\n  - {stage_yaml}\n",
                                             "test.yaml", base_dir))


def _shipped(name: str) -> PipelineRunner:
    path = PIPELINES / f"{name}.yaml"
    return PipelineRunner(load_pipeline_text(path.read_text(), str(path), PIPELINES))


def _boxes(runner: PipelineRunner, image: np.ndarray) -> list[tuple[float, tuple]]:
    result = runner.process_frame(Frame("photo", 0, None, image))
    return [(d.extra["confidence"], d.bbox) for d in result.detections]


# ----------------------------------------------------------------------------- decoder

def _yolox_rows(input_px: int = 64, classes: int = 2) -> np.ndarray:
    cells = sum((input_px // s) ** 2 for s in (8, 16, 32))
    return np.zeros((1, cells, 5 + classes), np.float32)


def test_yolox_decoder_reads_the_stride_grids() -> None:
    rows = _yolox_rows()
    # Stride 8 grid of a 64 px input: 8x8 cells, row-major; cell (3, 3) is row 27.
    rows[0, 27, :7] = [0.5, 0.5, math.log(2), math.log(4), 0.9, 0.8, 0.1]
    # First stride-16 cell (row 64): cx = (0.25 + 0) * 16.
    rows[0, 64, :7] = [0.25, 0.5, 0.0, 0.0, 0.5, 0.1, 0.9]
    found = decode_yolox([rows], (64, 64), (64, 64), 0.3)
    by_class = {c.class_id: c for c in found}
    assert by_class[0].confidence == pytest.approx(0.72)
    assert by_class[0].box == pytest.approx((20, 12, 16, 32))
    assert by_class[1].confidence == pytest.approx(0.45)
    assert by_class[1].box == pytest.approx((4 - 8, 8 - 8, 16, 16))
    with pytest.raises(ValueError, match=r"\[1, 84, 5 \+ classes\]"):
        decode_yolox([rows[:, :80]], (64, 64), (64, 64), 0.3)


def _yolox_profile(folder: Path, resize: str) -> Path:
    profile = folder / f"yolox-{resize}.yaml"
    profile.write_text(f"name: test-yolox\nformat: onnx\nmodel: yolox.onnx\n"
                       f"input_size: [64, 64]\ndecoder: yolox\nresize: {resize}\n"
                       "classes: [person, dog]\n")
    return profile


@pytest.mark.parametrize(("resize", "bbox"), [("letterbox", [40, 24, 32, 64]),
                                               ("stretch", [40, 18, 32, 48])])
def test_letterbox_boxes_map_back_to_the_frame(tmp_path: Path, resize: str,
                                               bbox: list[int]) -> None:
    """A 128x96 frame letterboxed into 64x64 is halved and padded below; stretched, it is
    halved across and shrunk by 2/3 down: the same network box maps back differently."""
    rows = _yolox_rows()
    rows[0, 27, :7] = [0.5, 0.5, math.log(2), math.log(4), 0.9, 0.8, 0.1]
    _onnx_constant_model(tmp_path / "yolox.onnx", rows)
    profile = _yolox_profile(tmp_path, resize)
    runner = _runner(f"dnn_detect: {{profile: {profile.name}, confidence: 0.5, "
                     "backend: opencv}", tmp_path)
    ((confidence, box),) = _boxes(runner, np.zeros((96, 128, 3), np.uint8))
    assert list(box) == bbox and confidence == pytest.approx(0.72)


def test_letterbox_pads_bottom_and_right_with_grey() -> None:
    profile = load_profile("yolox-nano-coco", REPO)
    image = np.full((100, 200, 3), 255, np.uint8)
    prepared = prepare(image, profile)
    assert prepared.blob.shape == (1, 3, 416, 416)
    assert prepared.covers == pytest.approx((200, 200))
    plane = prepared.blob[0, 0]
    assert plane[:200, :].min() == pytest.approx(255)  # the frame, scaled to 416x208
    assert plane[215:, :].max() == pytest.approx(114)  # the padding


def test_a_yolov5_export_is_not_taken_for_yolox(tmp_path: Path) -> None:
    _onnx_constant_model(tmp_path / "yolox.onnx", np.zeros((1, 50, 7), np.float32))
    profile = _yolox_profile(tmp_path, "letterbox")
    with pytest.raises(PipelineError, match="yolox decoder does not understand"):
        _runner(f"dnn_detect: {{profile: {profile.name}}}", tmp_path)


# ----------------------------------------------------------------------------- backends

@needs_yolox
def test_onnxruntime_and_opencv_give_the_same_outputs() -> None:
    pytest.importorskip("onnxruntime", reason="the onnxruntime extra is not installed")
    profile = load_profile("yolox-nano-coco", REPO)
    model = YOLOX_DIR / "yolox_nano.onnx"
    image = cv2.imread(str(PERSON_JPG)) if PERSON_JPG.is_file() else \
        np.random.default_rng(1).integers(0, 255, (360, 640, 3), np.uint8)
    blob = prepare(image, profile).blob
    by_opencv = OpenCvNetwork(load_net(profile, REPO, str(model))).run(blob)[0]
    by_ort = OnnxRuntimeNetwork(model).run(blob)[0]
    assert by_opencv.shape == by_ort.shape == (1, 3549, 85)
    assert np.abs(by_opencv - by_ort).max() < 1e-3


@needs_yolox
@pytest.mark.skipif(not PERSON_JPG.is_file(), reason=f"{PERSON_JPG} is absent")
def test_both_backends_find_the_same_person(yolox_on_path: None) -> None:
    pytest.importorskip("onnxruntime", reason="the onnxruntime extra is not installed")
    image = cv2.imread(str(PERSON_JPG))
    found = {backend: _boxes(_runner("dnn_detect: {profile: yolox-nano-coco, classes: "
                                     f"[person], backend: {backend}}}"), image)
             for backend in ("opencv", "onnxruntime")}
    ((c1, b1),) = found["opencv"]
    ((c2, b2),) = found["onnxruntime"]
    assert c1 == pytest.approx(c2, abs=1e-3) and np.abs(np.subtract(b1, b2)).max() <= 1


def test_backend_onnxruntime_without_the_extra_names_the_pip_command(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, cli) -> None:
    _onnx_constant_model(tmp_path / "yolox.onnx", _yolox_rows())
    _yolox_profile(tmp_path, "letterbox")
    pipeline = tmp_path / "p.yaml"
    pipeline.write_text("version: 1\nstages:\n  - dnn_detect: {profile: yolox-letterbox.yaml, "
                        "backend: onnxruntime}\n")
    monkeypatch.setitem(sys.modules, "onnxruntime", None)  # import onnxruntime -> ImportError
    result = cli("validate", pipeline)
    assert result.code == 2
    (line,) = result.stderr.strip().splitlines()
    assert line.startswith(f"aerovis: error: {pipeline}:3: stages[0].dnn_detect: ")
    assert line.endswith("backend onnxruntime needs the onnxruntime package; install it with: "
                         "pip install 'aerovis[onnxruntime]'")
    # auto falls back to OpenCV without the extra
    pipeline.write_text(pipeline.read_text().replace("onnxruntime", "auto"))
    assert cli("validate", pipeline).code == 0


def test_backend_onnxruntime_on_a_caffe_model_is_refused(tmp_path: Path) -> None:
    from test_person import _caffe_constant_model

    _caffe_constant_model(tmp_path, np.array([[0, 15, 0.9, 0.1, 0.1, 0.2, 0.2]]))
    with pytest.raises(PipelineError, match="backend onnxruntime runs ONNX models"):
        _runner("dnn_detect: {profile: mobilenet-ssd-voc, model: net.caffemodel, "
                "config: net.prototxt, backend: onnxruntime}", tmp_path)


# ----------------------------------------------------------------------------- model files

def test_a_missing_model_says_where_it_looked_and_how_to_get_it(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, cli) -> None:
    monkeypatch.setenv("AEROVIS_MODELS", str(tmp_path / "mine"))
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    result = cli("validate", "person-yolox")
    assert result.code == 2
    (line,) = result.stderr.strip().splitlines()
    assert "yolox-nano-coco model file not found; looked in" in line
    assert str(tmp_path / "mine") in line and str(tmp_path / "cache" / "aerovis" / "models") \
        in line
    assert "aerovis models fetch yolox-nano" in line and "aerovis models install" in line


# ----------------------------------------------------------------------------- slicing

def test_slices_cover_the_frame_and_know_their_interior_edges() -> None:
    rects = sized_slices(1280, 720, 416, 0.2)
    covered = np.zeros((720, 1280), bool)
    for r in rects:
        assert r.w <= 416 and r.h <= 416
        covered[r.y:r.y + r.h, r.x:r.x + r.w] = True
    assert covered.all()
    first, last = rects[0], rects[-1]
    assert first.interior == (False, False, True, True)
    assert last.interior == (True, True, False, False)
    assert rects[1].x < first.x + first.w - 0.2 * 416 + 1  # neighbours overlap by >= 20 %


def test_a_part_cut_by_a_slice_edge_joins_its_whole_or_is_dropped() -> None:
    rect = Rect(0, 0, 400, 400, (False, False, True, True))
    whole = Candidate(0, 0.6, (380.0, 100.0, 40.0, 80.0))   # from the neighbouring slice
    half = Candidate(0, 0.9, (380.0, 100.0, 20.0, 80.0))    # cut by the slice's right edge
    assert is_cut(half.box, rect) and not is_cut((100.0, 100.0, 40.0, 80.0), rect)
    (merged,) = merge([Found(half, True), Found(whole, False)], "ios", 0.6)
    assert merged.box == whole.box and merged.confidence == pytest.approx(0.9)
    assert merge([Found(half, True)], "ios", 0.6) == []  # half a person, nothing confirms it
    other_half = Candidate(0, 0.7, (390.0, 100.0, 30.0, 80.0))  # from an overlapping slice
    (joined,) = merge([Found(half, True), Found(other_half, True)], "iou", 0.0)
    assert joined.box == pytest.approx((380, 100, 40, 80))
    apart = Candidate(0, 0.8, (100.0, 100.0, 40.0, 80.0))
    assert len(merge([Found(whole, False), Found(apart, False)], "ios", 0.6)) == 2


def test_slicing_options_are_checked(tmp_path: Path) -> None:
    _onnx_constant_model(tmp_path / "yolox.onnx", _yolox_rows())
    profile = _yolox_profile(tmp_path, "letterbox")
    with pytest.raises(PipelineError, match="must be >= 32"):
        _runner(f"dnn_detect: {{profile: {profile.name}, slice_px: 16}}", tmp_path)
    with pytest.raises(PipelineError, match="one of tiles, slice_px and min_person_px"):
        _runner(f"dnn_detect: {{profile: {profile.name}, slice_px: 64, tiles: 2x2}}", tmp_path)
    runner = _runner(f"dnn_detect: {{profile: {profile.name}, slice_px: 640}}", tmp_path)
    with pytest.raises(PipelineError, match=r"slice_px 640 is larger than the 320x240 frame"):
        runner.process_frame(Frame("f", 0, None, np.zeros((240, 320, 3), np.uint8)))


def test_slice_px_larger_than_the_frame_exits_2_with_one_line(tmp_path: Path, cli) -> None:
    _onnx_constant_model(tmp_path / "yolox.onnx", _yolox_rows())
    _yolox_profile(tmp_path, "letterbox")
    pipeline = tmp_path / "p.yaml"
    pipeline.write_text("version: 1\nstages:\n  - dnn_detect: {profile: yolox-letterbox.yaml, "
                        "slice_px: 640, backend: opencv}\n")
    image = tmp_path / "small.png"
    cv2.imwrite(str(image), np.zeros((240, 320, 3), np.uint8))
    result = cli("detect", image, "--pipeline", pipeline, "-q")
    assert result.code == 2 and result.stdout == ""
    (line,) = result.stderr.strip().splitlines()
    assert "slice_px 640 is larger than the 320x240 frame" in line


def _field_of_people(count: int, person_px: int, seed: int) -> tuple[np.ndarray, list]:
    """A 1920x1080 frame of textured ground with `count` copies of the person photo,
    `person_px` tall, at random places; returns the frame and the truth boxes."""
    photo = cv2.imread(str(PERSON_JPG))
    crop = photo[95:390, 175:285]
    width = max(4, round(person_px * crop.shape[1] / crop.shape[0]))
    small = cv2.resize(crop, (width, person_px), interpolation=cv2.INTER_AREA)
    rng = np.random.default_rng(seed)
    ground = rng.normal(120, 18, (1080 // 8, 1920 // 8, 3)).clip(0, 255).astype(np.uint8)
    frame = cv2.resize(ground, (1920, 1080), interpolation=cv2.INTER_CUBIC)
    boxes: list[tuple[int, int, int, int]] = []
    while len(boxes) < count:
        x, y = int(rng.integers(20, 1900 - width)), int(rng.integers(20, 1060 - person_px))
        if all(abs(x - bx) > 3 * width or abs(y - by) > 2 * person_px for bx, by, *_ in boxes):
            frame[y:y + person_px, x:x + width] = small
            boxes.append((x, y, width, person_px))
    return frame, boxes


@needs_yolox
@pytest.mark.skipif(not PERSON_JPG.is_file(), reason=f"{PERSON_JPG} is absent")
@pytest.mark.parametrize("seed", [11, 12])
def test_person_aerial_finds_small_people_the_whole_frame_misses(yolox_on_path: None,
                                                                 seed: int) -> None:
    """People 60 px tall in a 1920x1080 frame are 23 px at the 416 px input: the whole-frame
    pass misses most; the sliced pipeline finds most, each once, with no half-people."""
    from aerovis.detectors.scoring import TruthImage

    frame, boxes = _field_of_people(8, 60, seed)
    truth = TruthImage("field", "aerial", boxes, [])
    whole = score_image(_boxes(_shipped("person-yolox"), frame), truth)
    sliced = score_image(_boxes(_shipped("person-aerial"), frame), truth)
    assert sliced.hits >= 6 and sliced.false <= 1
    assert sliced.hits >= whole.hits + 3


@needs_yolox
@pytest.mark.skipif(not PERSON_JPG.is_file(), reason=f"{PERSON_JPG} is absent")
def test_a_person_on_a_slice_border_is_reported_once_and_whole(yolox_on_path: None) -> None:
    photo = cv2.imread(str(PERSON_JPG))
    crop = cv2.resize(photo[95:390, 175:285], (60, 160), interpolation=cv2.INTER_AREA)
    rng = np.random.default_rng(3)
    frame = rng.normal(120, 15, (1080, 1920, 3)).clip(0, 255).astype(np.uint8)
    runner = _shipped("person-aerial")
    stage = runner.spec.stages[0]
    first = stage.slices(1920, 1080)[0]  # type: ignore[attr-defined]
    x = first.x + first.w - 30  # straddles the first slice's right edge
    frame[400:560, x:x + 60] = crop
    found = _boxes(runner, frame)
    assert len(found) == 1, found
    (_, box), = found
    assert score_image(found, __import__("aerovis.detectors.scoring", fromlist=["TruthImage"])
                       .TruthImage("f", "aerial", [(x, 400, 60, 160)], [])).hits == 1, box


# ----------------------------------------------------------------------------- real photos

def _score(runner: PipelineRunner, view: str) -> Tally:
    tally = Tally()
    for truth in load_truth(PEOPLE / "truth.jsonl"):
        if truth.view == view:
            image = cv2.imread(str(PEOPLE / truth.file))
            tally.add(score_image(_boxes(runner, image), truth))
    return tally


@needs_yolox
@needs_people
def test_person_yolox_on_real_ground_photos(yolox_on_path: None) -> None:
    runner = _shipped("person-yolox")
    ground = _score(runner, "ground")
    assert ground.recall >= 0.85 and ground.precision >= 0.9, vars(ground)
    assert _score(runner, "none").false == 0


@needs_yolox
@needs_people
def test_person_aerial_on_real_drone_photos_beats_the_whole_frame(yolox_on_path: None) -> None:
    aerial = _shipped("person-aerial")
    sliced = _score(aerial, "aerial")
    whole = _score(_shipped("person-yolox"), "aerial")
    assert sliced.recall >= whole.recall + 0.15 and sliced.precision >= 0.7, vars(sliced)
    assert _score(aerial, "none").false == 0


class _CountingNetwork:
    """Wraps a network and counts its passes."""

    def __init__(self, inner) -> None:
        self.inner, self.passes = inner, 0

    def run(self, blob: np.ndarray):
        self.passes += 1
        return self.inner.run(blob)


@pytest.mark.parametrize(("options", "passes", "found"), [
    ("slice_px: 64", 1 + 6, 6),       # whole frame + 3x2 slices; its box joins one slice's
    ("slice_px: 64, whole_frame: false", 6, 6),
    ("slice_px: 64, slices_when: nothing_found", 1, 1),   # the whole frame found someone
    ("slice_px: 64, min_box_px: 100", 7, 0),              # every box is under 100 px
])
def test_slice_passes_and_minimum_box(tmp_path: Path, options: str, passes: int,
                                      found: int) -> None:
    """A constant network that sees one 16x32 px person at the same input place in any
    image: one person per slice, and one in the whole 160x96 frame (at 2.5x, 40x80 px)."""
    rows = _yolox_rows()
    rows[0, 27, :7] = [0.5, 0.5, math.log(2), math.log(4), 0.9, 0.8, 0.1]
    _onnx_constant_model(tmp_path / "yolox.onnx", rows)
    profile = _yolox_profile(tmp_path, "letterbox")
    runner = _runner(f"dnn_detect: {{profile: {profile.name}, confidence: 0.5, "
                     f"classes: [person], backend: opencv, {options}}}", tmp_path)
    stage = runner.spec.stages[0]
    counter = _CountingNetwork(stage._net)  # type: ignore[attr-defined]
    stage._net = counter  # type: ignore[attr-defined]
    boxes = _boxes(runner, np.zeros((96, 160, 3), np.uint8))
    assert counter.passes == passes
    assert len(boxes) == found


# ----------------------------------------------------------------------------- slice size

@pytest.mark.parametrize(("person_input_px", "side"), [(None, 60), (32, 60), (48, 40)])
def test_person_input_px_sizes_the_slices(tmp_path: Path, person_input_px: int | None,
                                          side: int) -> None:
    """A 64 px input: a 30 px person reaches 32 px (the default) in 60 px slices, 48 px in
    40 px slices."""
    _onnx_constant_model(tmp_path / "yolox.onnx", _yolox_rows())
    profile = _yolox_profile(tmp_path, "letterbox")
    extra = "" if person_input_px is None else f", person_input_px: {person_input_px}"
    runner = _runner(f"dnn_detect: {{profile: {profile.name}, backend: opencv, "
                     f"min_person_px: 30{extra}}}", tmp_path)
    rects = runner.spec.stages[0].slices(320, 240)  # type: ignore[attr-defined]
    assert {(r.w, r.h) for r in rects} == {(side, side)}
    assert side_for_person(30, (416, 416), 48) == 260


def test_person_input_px_without_min_person_px_exits_2_with_one_line(tmp_path: Path,
                                                                      cli) -> None:
    _onnx_constant_model(tmp_path / "yolox.onnx", _yolox_rows())
    _yolox_profile(tmp_path, "letterbox")
    pipeline = tmp_path / "p.yaml"
    pipeline.write_text("version: 1\nstages:\n  - dnn_detect: {profile: yolox-letterbox.yaml, "
                        "slice_px: 64, person_input_px: 48, backend: opencv}\n")
    image = tmp_path / "small.png"
    cv2.imwrite(str(image), np.zeros((240, 320, 3), np.uint8))
    result = cli("detect", image, "--pipeline", pipeline, "-q")
    assert result.code == 2 and result.stdout == ""
    (line,) = result.stderr.strip().splitlines()
    assert "person_input_px needs min_person_px" in line


def test_onnxruntime_threads_sleep_between_passes(tmp_path: Path) -> None:
    """Spinning worker threads halve the speed on a shared 2-core machine."""
    pytest.importorskip("onnxruntime", reason="the onnxruntime extra is not installed")
    _onnx_constant_model(tmp_path / "yolox.onnx", _yolox_rows())
    options = OnnxRuntimeNetwork(tmp_path / "yolox.onnx")._session.get_session_options()
    assert options.get_session_config_entry("session.intra_op.allow_spinning") == "0"


def _small_pedestrians(person_px: int) -> tuple[np.ndarray, TruthImage]:
    """The Penn-Fudan photos shrunk so that their people are about `person_px` tall, pasted
    on a real 1920x1080 drone frame with nobody in it; the truth boxes scale exactly."""
    truth = [t for t in load_truth(PEOPLE / "truth.jsonl") if t.file.startswith("pennfudan")]
    frame = cv2.imread(str(PEOPLE / "auair_20190906150731_x_0003577.jpg"))
    persons, ignore = [], []
    for i, t in enumerate(truth):
        photo = cv2.imread(str(PEOPLE / t.file))
        scale = person_px / float(np.median([p[3] for p in t.persons]))
        small = cv2.resize(photo, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA)
        x, y = 40 + (i % 5) * 380, 60 + (i // 5) * 340
        frame[y:y + small.shape[0], x:x + small.shape[1]] = small
        persons += [(x + b[0] * scale, y + b[1] * scale, b[2] * scale, b[3] * scale)
                    for b in t.persons]
        ignore += [(x + b[0] * scale, y + b[1] * scale, b[2] * scale, b[3] * scale)
                   for b in t.ignore]
    return frame, TruthImage("pedestrians", "rendered", persons, ignore)


@needs_yolox
@needs_people
def test_person_aerial_finds_real_people_shrunk_to_35_px(yolox_on_path: None) -> None:
    """Real pedestrians shrunk to 35 px (exact truth) on a real drone frame: 8 px at the
    whole-frame input, which finds none; the shipped slices (35 px at the input) find 18 of
    31, person_input_px 48 (52 px at the input) 26 (measured with onnxruntime and OpenCV)."""
    frame, truth = _small_pedestrians(35)
    whole = score_image(_boxes(_shipped("person-yolox"), frame), truth)
    shipped = score_image(_boxes(_shipped("person-aerial"), frame), truth)
    path = PIPELINES / "person-aerial.yaml"
    larger = PipelineRunner(load_pipeline_text(
        path.read_text().replace("person_input_px: 32", "person_input_px: 48"), str(path),
        PIPELINES))
    found_48 = score_image(_boxes(larger, frame), truth)
    assert whole.hits <= 2
    assert shipped.recall >= 0.5 and shipped.precision >= 0.9, vars(shipped)
    assert found_48.recall >= shipped.recall + 0.15 and found_48.precision >= 0.9, \
        vars(found_48)
