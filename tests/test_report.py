"""`aerovis report` read back: the HTML is parsed, its embedded images decoded, and the data
behind each plot and table compared with the JSON lines it was made from."""

from __future__ import annotations

import base64
import json
import shutil
import subprocess
import sys
from collections import Counter
from html.parser import HTMLParser
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest

from aerovis.annotate.overlay import draw_record

from conftest import CLIP, REPO, SAMPLES, read_frames, read_jsonl

pytest.importorskip("matplotlib", reason="aerovis report needs the report extra (matplotlib)")


class Page(HTMLParser):
    """The parts of the report the tests read: images, embedded data, label rows, links."""

    def __init__(self, text: str) -> None:
        super().__init__()
        self.images: list[dict[str, str]] = []
        self.data: dict[str, Any] = {}
        self.label_rows: list[list[str]] = []
        self.references: list[str] = []
        self.thumb_frames: list[int] = []
        self.tags: Counter[str] = Counter()
        self._script_key: str | None = None
        self._row: list[str] | None = None
        self._cell: list[str] | None = None
        self.feed(text)

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        values = {k: v or "" for k, v in attrs}
        self.tags[tag] += 1
        for key in ("src", "href"):
            if key in values:
                self.references.append(values[key])
        if tag == "img":
            self.images.append(values)
        if tag == "script":
            self._script_key = values.get("data-key", "")
        if tag == "tr" and "data-label" in values:
            self._row = []
        if tag == "td" and self._row is not None:
            self._cell = []
        if tag == "figure" and "thumb" in values.get("class", ""):
            self.thumb_frames.append(int(values["data-frame"]))

    def handle_endtag(self, tag: str) -> None:
        if tag == "td" and self._row is not None and self._cell is not None:
            self._row.append("".join(self._cell).strip())
            self._cell = None
        if tag == "tr" and self._row is not None:
            self.label_rows.append(self._row)
            self._row = None
        if tag == "script":
            self._script_key = None

    def handle_data(self, data: str) -> None:
        if self._script_key is not None:
            self.data[self._script_key] = json.loads(data)
        if self._cell is not None:
            self._cell.append(data)


def _decode_data_uri(uri: str) -> np.ndarray:
    head, payload = uri.split(",", 1)
    assert head in ("data:image/png;base64", "data:image/jpeg;base64"), head
    image = cv2.imdecode(np.frombuffer(base64.b64decode(payload), np.uint8), cv2.IMREAD_COLOR)
    assert image is not None
    return image


def _not_blank(image: np.ndarray) -> bool:
    gray = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
    return float(gray.std()) > 10 and float((gray < 200).mean()) > 0.01


@pytest.fixture(scope="module")
def clip_report(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, Path]:
    folder = tmp_path_factory.mktemp("report")
    records = folder / "det.jsonl"
    from conftest import run_process
    assert run_process("detect", CLIP, "--out", records).returncode == 0
    result = run_process("report", records, "--input", CLIP, "--png", folder / "png",
                         "--thumbnails", "10")
    assert result.returncode == 0, result.stderr
    return records, folder / "det.html", folder / "png"


def test_the_page_is_self_contained(clip_report) -> None:
    _, page_path, _ = clip_report
    page = Page(page_path.read_text())
    assert page.references and all(r.startswith(("data:", "#")) for r in page.references)
    assert page.tags["link"] == 0 and page.tags["iframe"] == 0
    assert "http://" not in page_path.read_text() and "https://" not in page_path.read_text()


def test_label_table_and_plot_data_match_the_json_lines(clip_report) -> None:
    records_path, page_path, _ = clip_report
    records = read_frames(records_path)
    page = Page(page_path.read_text())
    counts = Counter(d["label"] for r in records for d in r["detections"])
    frames = Counter(label for r in records for label in {d["label"] for d in r["detections"]})
    assert page.label_rows == [[label, str(counts[label]), str(frames[label])]
                               for label in sorted(counts)]
    per_frame = page.data["source-0/detections"]
    assert per_frame["x"] == [r["t"] for r in records]
    assert per_frame["counts"]["obstacle"] == [len(r["detections"]) for r in records]
    centre = page.data["source-0/centre"]["obstacle"]
    with_detections = [(r["t"], d) for r in records for d in r["detections"]]
    assert centre["center_x"] == [[t, d["center"][0]] for t, d in with_detections]
    assert centre["center_y"] == [[t, d["center"][1]] for t, d in with_detections]
    size = page.data["source-0/size"]["obstacle"]
    assert size["radius_px"] == [[t, d["radius_px"]] for t, d in with_detections]
    assert size["area_px"] == [[t, d["area_px"]] for t, d in with_detections]
    # This run has no metric area and no confidence: those plots are left out, and said so.
    assert "source-0/area_m2" not in page.data and "source-0/confidence" not in page.data
    assert "no area_m2 in these records" in page_path.read_text()


def test_embedded_plots_decode_and_match_the_png_files(clip_report) -> None:
    _, page_path, png_dir = clip_report
    page = Page(page_path.read_text())
    plots = [img for img in page.images if img["src"].startswith("data:image/png")]
    assert len(plots) == 3
    files = sorted(png_dir.iterdir())
    assert [p.name for p in files] == ["red-obstacle.mp4-centre.png",
                                       "red-obstacle.mp4-detections.png",
                                       "red-obstacle.mp4-size.png"]
    embedded = {base64.b64decode(img["src"].split(",", 1)[1]) for img in plots}
    assert embedded == {p.read_bytes() for p in files}
    for img in plots:
        image = _decode_data_uri(img["src"])
        assert image.shape[1] >= 500 and _not_blank(image)


def test_contact_sheet_shows_the_annotated_frames_evenly_spread(clip_report) -> None:
    records_path, page_path, _ = clip_report
    records = read_frames(records_path)
    page = Page(page_path.read_text())
    with_detections = [r["frame"] for r in records if r["detections"]]
    assert len(page.thumb_frames) == 10
    assert page.thumb_frames[0] == with_detections[0]
    assert page.thumb_frames[-1] == with_detections[-1]
    gaps = np.diff([with_detections.index(f) for f in page.thumb_frames])
    assert gaps.max() - gaps.min() <= 1  # evenly spread over the frames with detections
    capture = cv2.VideoCapture(str(CLIP))
    frames = []
    while True:
        ok, image = capture.read()
        if not ok:
            break
        frames.append(image)
    thumbs = [img for img in page.images if img["src"].startswith("data:image/jpeg")]
    for frame, img in zip(page.thumb_frames, thumbs, strict=True):
        thumb = _decode_data_uri(img["src"])
        expected = cv2.resize(draw_record(frames[frame], records[frame]).image,
                              (thumb.shape[1], thumb.shape[0]), interpolation=cv2.INTER_AREA)
        assert np.abs(thumb.astype(int) - expected.astype(int)).mean() < 4


def test_metric_and_confidence_histograms_hold_every_value(cli, tmp_path: Path) -> None:
    facades = SAMPLES / "facades"
    records = tmp_path / "facades.jsonl"
    result = cli("detect", facades / "brick-3m.jpg", facades / "plain-3m.jpg",
                 "--pipeline", "entry-points", "-c", REPO / "calibrations/sample-1280x720.yaml",
                 "--distance", "3", "--out", records, "-q")
    assert result.code == 0, result.stderr
    lines = read_jsonl(records)
    # Add detector-style records with confidence to the same file, as a person run has.
    rng = np.random.default_rng(5)
    scores = [round(float(s), 3) for s in rng.uniform(0.3, 0.99, 40)]
    people = [{"source": "people.mp4", "frame": i, "t": i / 30, "proceed": True,
               "detections": [{"label": "person", "bbox": [10, 10, 20, 40],
                               "center": [20.0, 30.0], "area_px": 800.0, "confidence": s}]}
              for i, s in enumerate(scores)]
    records.write_text("".join(json.dumps(r) + "\n" for r in lines + people))
    result = cli("report", records, "-o", tmp_path / "r.html")
    assert result.code == 0, result.stderr
    page = Page((tmp_path / "r.html").read_text())
    sources = {r["source"] for r in lines}
    metric_values = sorted(d["area_m2"] for r in lines for d in r["detections"])
    histograms = [page.data[f"source-{i}/area_m2"] for i in range(len(sources))]
    shown = sorted(v for h in histograms for values in h["values"].values() for v in values)
    assert shown == metric_values and len(metric_values) >= 4
    confidence = page.data[f"source-{len(sources)}/confidence"]
    assert confidence["values"] == {"person": scores}
    counts, _ = np.histogram(scores, bins=confidence["edges"])
    assert counts.sum() == len(scores)
    # Images have no time: their plots run over the frame index.
    assert page.data["source-0/detections"]["x"] == [0.0]


@pytest.mark.skipif(shutil.which("chromium") is None,
                    reason="Chromium is not installed (apt-get install chromium)")
def test_chromium_renders_the_report(clip_report, tmp_path: Path) -> None:
    _, page_path, _ = clip_report
    shot = tmp_path / "shot.png"
    command = ["chromium", "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
               "--no-first-run", "--disable-background-networking", "--disable-component-update",
               "--disable-sync", f"--user-data-dir={tmp_path / 'profile'}",
               "--window-size=1200,1800", f"--screenshot={shot}", page_path.resolve().as_uri()]
    subprocess.run(command, capture_output=True, timeout=90, check=False)
    image = cv2.imread(str(shot))
    assert image is not None, "Chromium wrote no screenshot"
    assert image.shape[:2] == (1800, 1200)
    assert _not_blank(image)
    # The plots were drawn: the page shows the obstacle colour (darkened amber) somewhere.
    hsv = cv2.cvtColor(image, cv2.COLOR_BGR2HSV)
    amber = cv2.inRange(hsv, (20, 120, 100), (35, 255, 255))
    assert amber.mean() > 0.5


# ---- bad input --------------------------------------------------------------------------


def _one_line_error(result, code: int, words: str) -> None:
    assert result.code == code, result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("aerovis: error: "), result.stderr
    assert "Traceback" not in result.stderr and words in lines[0], lines[0]


def test_a_report_with_no_records_exits_3(cli, tmp_path: Path) -> None:
    empty = tmp_path / "empty.jsonl"
    empty.write_text("\n")
    _one_line_error(cli("report", empty), 3, "has no records")
    events = tmp_path / "events.jsonl"
    events.write_text('{"source": "a.mp4", "frame": 3, "t": 0.1, "event": "approach"}\n')
    _one_line_error(cli("report", events), 3, "only 1 event record(s)")
    assert not (tmp_path / "empty.html").exists()


def test_png_pointing_at_a_file_exits_3(cli, tmp_path: Path) -> None:
    records = tmp_path / "det.jsonl"
    assert cli("detect", CLIP, "--max-frames", "3", "--out", records, "-q").code == 0
    blocker = tmp_path / "plots.png"
    blocker.write_text("x")
    _one_line_error(cli("report", records, "--png", blocker), 3, "is a file, not a folder")


def test_report_outputs_naming_an_input_are_refused(cli, tmp_path: Path) -> None:
    records = tmp_path / "det.jsonl"
    assert cli("detect", CLIP, "--max-frames", "3", "--out", records, "-q").code == 0
    before = records.read_text()
    _one_line_error(cli("report", records, "-o", records), 2, "is one of the inputs")
    assert records.read_text() == before
    _one_line_error(cli("report", records, "-o", tmp_path / "no" / "r.html"), 3,
                    "cannot write report")
    _one_line_error(cli("report", records, "-o", tmp_path), 3, "cannot write report")
    link = tmp_path / "link.html"
    link.symlink_to(tmp_path / "real.html")
    assert cli("report", records, "-o", link).code == 0
    assert link.is_symlink() and "<html" in (tmp_path / "real.html").read_text().lower()


@pytest.mark.parametrize("detection, words", [
    ({"label": "obstacle", "bbox": "abc"}, "`bbox` must be [x, y, w, h]"),
    ({"label": "obstacle", "bbox": [10, 10, -5, -5]}, "`bbox` must be [x, y, w, h]"),
    ({"label": 5, "bbox": [1, 1, 2, 2]}, "`label` must be non-empty text"),
    ({"label": "obstacle", "bbox": [1, 1, 2, 2], "confidence": "high"}, "`confidence` must be"),
    ("x", "a detection must be an object"),
])
def test_records_report_would_misdraw_are_refused(cli, tmp_path: Path, detection,
                                                   words: str) -> None:
    records = tmp_path / "det.jsonl"
    good = {"source": "clip.mp4", "frame": 0, "t": 0.0, "detections": []}
    bad = {**good, "frame": 1, "detections": [detection]}
    records.write_text(json.dumps(good) + "\n" + json.dumps(bad) + "\n")
    _one_line_error(cli("report", records, "-o", tmp_path / "r.html"), 3, "det.jsonl:2: ")
    _one_line_error(cli("report", records, "-o", tmp_path / "r.html"), 3, words)
    assert not (tmp_path / "r.html").exists()


def test_what_detect_writes_is_reported_whatever_it_holds(cli, tmp_path: Path) -> None:
    """A detector's score above 1 (hog_detect's SVM margin) and a frame written twice (the
    same picture given twice to one run) are what detect writes: report takes them."""
    records = tmp_path / "det.jsonl"
    frame = {"source": "a.png", "frame": 0, "t": None,
             "detections": [{"label": "person", "bbox": [1, 1, 20, 40], "center": [11, 21],
                             "confidence": 1.012}]}
    records.write_text(json.dumps(frame) + "\n" + json.dumps(frame) + "\n")
    result = cli("report", records, "-o", tmp_path / "r.html")
    assert result.code == 0, result.stderr
    assert (tmp_path / "r.html").is_file()


def test_records_nested_too_deep_are_refused(cli, tmp_path: Path) -> None:
    deep = tmp_path / "deep.jsonl"
    deep.write_text("[" * 100_000 + "\n")
    _one_line_error(cli("report", deep), 3,
                    "deep.jsonl:1: not an aerovis frame record (JSON nested too deep")


def test_report_input_for_other_records_is_refused(cli, tmp_path: Path) -> None:
    records = tmp_path / "det.jsonl"
    assert cli("detect", SAMPLES / "images", "--out", records, "-q").code == 0
    _one_line_error(cli("report", records, "--input", CLIP), 2, "none of its frames")


def test_without_matplotlib_one_line_names_the_extra(cli, tmp_path: Path,
                                                     monkeypatch: pytest.MonkeyPatch) -> None:
    records = tmp_path / "det.jsonl"
    assert cli("detect", CLIP, "--max-frames", "3", "--out", records, "-q").code == 0
    monkeypatch.setitem(sys.modules, "matplotlib", None)
    _one_line_error(cli("report", records), 2, "pip install 'aerovis[report]'")


def test_contact_sheet_of_an_image_folder(cli, tmp_path: Path) -> None:
    records = tmp_path / "images.jsonl"
    assert cli("detect", SAMPLES / "images", "--out", records, "-q").code == 0
    result = cli("report", records, "--input", SAMPLES / "images", "-o", tmp_path / "r.html")
    assert result.code == 0, result.stderr
    page = Page((tmp_path / "r.html").read_text())
    with_detections = [r for r in read_jsonl(records) if r["detections"]]
    assert len(page.thumb_frames) == len(with_detections) >= 2
    assert f"{len(with_detections)} thumbnail(s)" in result.stderr
