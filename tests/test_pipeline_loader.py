"""Pipeline files: every mistake gets file, line, key path and a remedy; exit code 2."""

from __future__ import annotations

from pathlib import Path

import pytest

from aerovis.errors import PipelineError
from aerovis.pipeline.loader import load_pipeline_file, load_pipeline_text
from aerovis.pipeline.shipped import resolve_pipeline, shipped_pipelines

HEAD = "version: 1\nstages:\n  - hsv_mask: {ranges: [[[0, 100, 20], [5, 255, 255]]]}\n"
TAIL = "  - contours: {}\n  - emit: {}\n"

def test_bare_stage_names_and_null_parameters_take_defaults() -> None:
    spec = load_pipeline_text(HEAD + "  - contours:\n  - emit\n", "x.yaml", Path("."))
    assert [s.name for s in spec.stages] == ["hsv_mask", "contours", "emit"]
    assert spec.stages[2].params.label == "object"
    assert spec.name == "pipeline"


def test_wrapping_hue_range_is_accepted() -> None:
    spec = load_pipeline_text(
        "version: 1\nstages:\n  - hsv_mask: {ranges: [[[175, 100, 20], [5, 255, 255]]]}\n" + TAIL,
        "x.yaml", Path("."),
    )
    assert spec.stages[0].params.ranges == [[[175, 100, 20], [5, 255, 255]]]


def test_shipped_pipelines_all_validate(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Every shipped pipeline loads; those whose model files a user fetches or brings get
    them on the search path: the shared YOLOX-Nano copy and a test-built Caffe SSD."""
    import numpy as np
    from test_person import _caffe_constant_model

    _caffe_constant_model(tmp_path, np.array([[0, 15, 0.9, 0.1, 0.1, 0.2, 0.2]]))
    (tmp_path / "net.caffemodel").rename(tmp_path / "MobileNetSSD_deploy.caffemodel")
    (tmp_path / "net.prototxt").rename(tmp_path / "MobileNetSSD_deploy.prototxt")
    yolox = Path(__file__).resolve().parents[1].parent / "shared" / "models" / "yolox-nano"
    monkeypatch.setenv("AEROVIS_MODELS", f"{tmp_path}:{yolox}")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    shipped = shipped_pipelines()
    assert {"red-obstacle", "red-obstacle-paper"} <= set(shipped)
    for name, path in shipped.items():
        if "yolox" in path.read_text() and not (yolox / "yolox_nano.onnx").is_file():
            with pytest.raises(PipelineError, match="model file not found"):
                load_pipeline_file(path)
            continue
        spec = load_pipeline_file(path)
        assert spec.name == name
        assert spec.description


def test_pipeline_names_resolve_and_unknown_names_list_shipped(tmp_path: Path) -> None:
    assert resolve_pipeline("red-obstacle").name == "red-obstacle.yaml"
    with pytest.raises(PipelineError, match=r"shipped: .*red-obstacle"):
        resolve_pipeline("red-obstacel")
    with pytest.raises(PipelineError, match="pipeline file not found"):
        load_pipeline_file(tmp_path / "missing.yaml")


def test_a_relative_pipeline_path_names_the_file_it_read(cli, tmp_path: Path, monkeypatch) -> None:
    (tmp_path / "mine.yaml").write_text(HEAD + TAIL)
    monkeypatch.chdir(tmp_path)
    result = cli("validate", "mine.yaml")
    assert result.code == 0
    assert result.stdout.startswith("ok: mine.yaml: pipeline 'mine', 3 stages")


def test_relative_paths_resolve_against_the_pipeline_file(tmp_path: Path, monkeypatch) -> None:
    (tmp_path / "conf").mkdir()
    pipeline = tmp_path / "conf" / "p.yaml"
    pipeline.write_text(HEAD + TAIL)
    monkeypatch.chdir(tmp_path)
    spec = load_pipeline_file(Path("conf/p.yaml"))
    setup = spec.stages[0].setup
    assert setup.resolve("models/net.onnx") == tmp_path / "conf" / "models" / "net.onnx"
    assert setup.resolve("/abs/net.onnx") == Path("/abs/net.onnx")


def test_yaml_words_like_on_stay_keys() -> None:
    text = HEAD + "  - morphology: {op: close, on: mask}\n" + TAIL
    spec = load_pipeline_text(text, "x.yaml", Path("."))
    assert spec.stages[1].params.on == "mask"
