"""`aerovis calibrate`: a reference object at a known distance, chessboards, and refusals."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from aerovis.calibration import load_calibration

from conftest import SAMPLES

REFERENCE = SAMPLES / "facades" / "calibration-type1-1m.jpg"


def test_reference_calibration_writes_the_focal_length(cli, tmp_path, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    result = cli("calibrate", REFERENCE, "--area", "0.22", "--dist", "1")
    assert result.code == 0, result.stderr
    path = Path(result.stdout.strip())
    assert path == Path("calibrations/camera-1280x720.yaml")
    calibration = load_calibration(tmp_path / path)
    assert calibration.image_size == (1280, 720)
    assert calibration.fx_px == pytest.approx(900, rel=0.01)  # the renderer's camera
    assert calibration.source["pipeline"] == "entry-points"
    assert calibration.source["area_m2"] == 0.22 and calibration.source["distance_m"] == 1.0
    assert "focal length" in result.stderr


def test_shipped_sample_calibration_is_what_calibrate_writes(cli, tmp_path) -> None:
    out = tmp_path / "c.yaml"
    assert cli("calibrate", REFERENCE, "--area", "0.22", "--dist", "1", "--camera", "sample",
               "--out", out).code == 0
    shipped = load_calibration(SAMPLES.parent / "calibrations" / "sample-1280x720.yaml")
    # Within a millionth: the same code on the same picture, though on another CPU a float
    # path may round differently; a change to the stages moves it by more (8e-6 last).
    assert load_calibration(out).fx_px == pytest.approx(shipped.fx_px, rel=1e-6)


def _two_windows(tmp_path: Path) -> Path:
    image = np.full((720, 1280, 3), 185, np.uint8)
    cv2.rectangle(image, (200, 200), (400, 450), (40, 40, 40), -1)
    cv2.rectangle(image, (800, 200), (1000, 450), (40, 40, 40), -1)
    path = tmp_path / "two.png"
    cv2.imwrite(str(path), image)
    return path


def test_ambiguous_pictures_are_refused_and_roi_resolves_them(cli, tmp_path) -> None:
    two = _two_windows(tmp_path)
    refused = cli("calibrate", two, "--area", "0.1", "--dist", "1", "--out", tmp_path / "a.yaml")
    assert refused.code == 2 and "objects of similar size" in refused.stderr
    assert "--roi" in refused.stderr and not (tmp_path / "a.yaml").exists()
    chosen = cli("calibrate", two, "--area", "0.1", "--dist", "1", "--roi", "700,100,400,400",
                 "--out", tmp_path / "b.yaml")
    assert chosen.code == 0, chosen.stderr
    assert load_calibration(tmp_path / "b.yaml").source["bbox"][0] >= 790


def _chessboard_views(folder: Path, matrix: np.ndarray, square_m: float) -> list[Path]:
    """Pictures of a 9x6-corner board in several poses, rendered with `matrix`."""
    px = 40  # board texture pixels per square
    board = np.full((8 * px, 11 * px), 255, np.uint8)
    for row in range(7):
        for col in range(10):
            if (row + col) % 2 == 0:
                board[(row + 1) * px:(row + 2) * px, (col + 1) * px:(col + 2) * px] = 0
    texture_to_board = np.array([[square_m / px, 0, -square_m],
                                 [0, square_m / px, -square_m], [0, 0, 1]])
    paths = []
    poses = [((0.0, 0.0, 0.0), (-0.1, -0.07, 0.6)), ((0.3, 0.0, 0.1), (-0.12, -0.06, 0.7)),
             ((0.0, 0.35, -0.1), (-0.08, -0.08, 0.65)), ((-0.3, 0.2, 0.0), (-0.1, -0.05, 0.8)),
             ((0.2, -0.3, 0.2), (-0.15, -0.1, 0.75)), ((-0.25, -0.25, -0.15), (-0.1, -0.1, 0.7))]
    for index, (rvec, tvec) in enumerate(poses):
        rotation, _ = cv2.Rodrigues(np.array(rvec))
        plane_to_image = matrix @ np.column_stack([rotation[:, 0], rotation[:, 1], tvec])
        view = cv2.warpPerspective(board, plane_to_image @ texture_to_board, (1280, 720),
                                   flags=cv2.INTER_AREA, borderValue=255)
        path = folder / f"board{index}.png"
        cv2.imwrite(str(path), view)
        paths.append(path)
    return paths


def test_chessboards_give_the_camera_matrix(cli, tmp_path) -> None:
    matrix = np.array([[800.0, 0, 640.0], [0, 800.0, 360.0], [0, 0, 1]])
    views = _chessboard_views(tmp_path, matrix, 0.025)
    out = tmp_path / "board.yaml"
    result = cli("calibrate", *views, "--chessboard", "9x6", "--square-m", "0.025",
                 "--out", out)
    assert result.code == 0, result.stderr
    assert "reprojection error RMS" in result.stderr
    calibration = load_calibration(out)
    assert calibration.fx_px == pytest.approx(800, rel=0.01)
    assert calibration.fy_px == pytest.approx(800, rel=0.01)
    assert calibration.cx_px == pytest.approx(640, abs=8)
    assert calibration.source["reprojection_rms_px"] < 0.5
    assert len(calibration.dist_coeffs or ()) == 5


def test_undistort_uses_a_chessboard_calibration(cli, tmp_path) -> None:
    matrix = np.array([[800.0, 0, 640.0], [0, 800.0, 360.0], [0, 0, 1]])
    views = _chessboard_views(tmp_path, matrix, 0.025)
    board = tmp_path / "board.yaml"
    assert cli("calibrate", *views, "--chessboard", "9x6", "--square-m", "0.025",
               "--out", board).code == 0
    pipeline = tmp_path / "p.yaml"
    pipeline.write_text(
        "version: 1\nstages:\n  - undistort: {calibration: board.yaml}\n  - gray\n"
        "  - intensity_mask: {dark: {percentile: 50, factor: 0.5}}\n"
        "  - contours: {min_area_px: 100}\n  - emit: {label: square}\n"
    )
    result = cli("detect", views[0], "-p", pipeline, "-q")
    assert result.code == 0, result.stderr
    assert len(result.records[0]["detections"]) > 10  # the board's black squares survive
    no_distortion = tmp_path / "plain.yaml"
    no_distortion.write_text((tmp_path / "board.yaml").read_text().split("dist_coeffs")[0]
                             + "camera: x\n")
    refused = cli("detect", views[0], "-p", pipeline, "-c", no_distortion)
    assert refused.code == 2 and "distortion coefficients" in refused.stderr


def test_chessboard_reports_each_view_and_warns_below_ten_views(cli, tmp_path) -> None:
    matrix = np.array([[800.0, 0, 640.0], [0, 800.0, 360.0], [0, 0, 1]])
    views = _chessboard_views(tmp_path, matrix, 0.025)
    result = cli("calibrate", *views, "--chessboard", "9x6", "--square-m", "0.025",
                 "--out", tmp_path / "board.yaml")
    assert result.code == 0, result.stderr
    for view in views:
        assert f"{view}: reprojection error " in result.stderr
    assert "fx 80" in result.stderr and " +/- " in result.stderr
    assert "warning: 6 views; OpenCV recommends 10 or more" in result.stderr
    assert "faces the same way" not in result.stderr and "uncertain" not in result.stderr
    source = load_calibration(tmp_path / "board.yaml").source
    assert source["tilt_spread_deg"] > 20 and 0 < source["fx_sd_px"] < 16


def test_views_of_a_board_facing_one_way_are_flagged(cli, tmp_path) -> None:
    """Three copies of one view satisfy the minimum but cannot fix the focal length (OpenCV
    returns about 11600 px for an 800 px camera): the result is written with a warning."""
    matrix = np.array([[800.0, 0, 640.0], [0, 800.0, 360.0], [0, 0, 1]])
    first = _chessboard_views(tmp_path, matrix, 0.025)[0]
    result = cli("calibrate", first, first, first, "--chessboard", "9x6", "--square-m",
                 "0.025", "--out", tmp_path / "same.yaml")
    assert result.code == 0, result.stderr
    assert "warning: the board faces the same way in every view" in result.stderr
    assert load_calibration(tmp_path / "same.yaml").fx_px > 2000  # the failure it warns of


def test_calibrate_keeps_an_existing_file_unless_forced(cli, tmp_path, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    default = tmp_path / "calibrations" / "camera-1280x720.yaml"
    default.parent.mkdir()
    default.write_text("kept: true\n")
    refused = cli("calibrate", REFERENCE, "--area", "0.22", "--dist", "1")
    assert refused.code == 2 and "already exists" in refused.stderr
    assert "--force" in refused.stderr and default.read_text() == "kept: true\n"
    forced = cli("calibrate", REFERENCE, "--area", "0.22", "--dist", "1", "--force")
    assert forced.code == 0, forced.stderr
    assert load_calibration(default).fx_px == pytest.approx(900, rel=0.01)
    assert [p.name for p in default.parent.iterdir()] == ["camera-1280x720.yaml"]


def test_an_object_cut_by_the_picture_edge_is_no_reference(cli, tmp_path) -> None:
    image = np.full((720, 1280, 3), 185, np.uint8)
    cv2.rectangle(image, (0, 600), (1279, 719), (40, 40, 40), -1)  # a dark floor
    path = tmp_path / "floor.png"
    cv2.imwrite(str(path), image)
    refused = cli("calibrate", path, "--area", "0.22", "--dist", "1", "-o", tmp_path / "c.yaml")
    assert refused.code == 2 and "touches the picture's edge" in refused.stderr
    assert len(refused.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "c.yaml").exists()
    # A window seen whole beside the floor is taken, the floor left out.
    cv2.rectangle(image, (500, 100), (700, 300), (40, 40, 40), -1)
    cv2.imwrite(str(path), image)
    taken = cli("calibrate", path, "--area", "0.22", "--dist", "1", "-o", tmp_path / "c.yaml")
    assert taken.code == 0, taken.stderr
    x, y, _, _ = load_calibration(tmp_path / "c.yaml").source["bbox"]
    assert abs(x - 500) <= 3 and abs(y - 100) <= 3


def test_calibrate_never_writes_over_its_pipeline(cli, tmp_path) -> None:
    pipeline = tmp_path / "ep.yaml"
    text = (SAMPLES.parent / "pipelines" / "entry-points.yaml").read_text()
    pipeline.write_text(text)
    refused = cli("calibrate", REFERENCE, "--area", "0.22", "--dist", "1", "-p", pipeline,
                  "-o", pipeline, "--force")
    assert refused.code == 2 and "is one of the inputs" in refused.stderr
    assert len(refused.stderr.strip().splitlines()) == 1
    assert pipeline.read_text() == text


def test_the_calibrations_readme_names_every_shipped_file() -> None:
    folder = SAMPLES.parent / "calibrations"
    readme = (folder / "README.md").read_text()
    shipped = sorted(p.name for p in folder.glob("*.yaml"))
    assert shipped and all(f"`{name}`" in readme for name in shipped)
