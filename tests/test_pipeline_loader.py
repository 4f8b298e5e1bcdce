"""Pipeline files: every mistake gets file, line, key path and a remedy; exit code 2."""

from __future__ import annotations

from pathlib import Path

import pytest

from aerovis.errors import PipelineError
from aerovis.pipeline.loader import load_pipeline_file, load_pipeline_text
from aerovis.pipeline.shipped import resolve_pipeline, shipped_pipelines
from aerovis.stages import REGISTRY

HEAD = "version: 1\nstages:\n  - hsv_mask: {ranges: [[[0, 100, 20], [5, 255, 255]]]}\n"
TAIL = "  - contours: {}\n  - emit: {}\n"

BAD = {
    "negative iterations": (
        HEAD + "  - morphology: {op: erode, iterations: -1}\n" + TAIL,
        "x.yaml:4: stages[1].morphology.iterations: must be >= 0 (got -1)",
    ),
    "wrong type": (
        HEAD + "  - morphology: {op: erode, iterations: two}\n" + TAIL,
        "x.yaml:4: stages[1].morphology.iterations: must be a whole number (got 'two')",
    ),
    "float for an int": (
        HEAD + "  - morphology: {op: erode, iterations: 2.0}\n" + TAIL,
        "stages[1].morphology.iterations: must be a whole number (got 2.0)",
    ),
    "hue above 179": (
        "version: 1\nstages:\n  - hsv_mask: {ranges: [[[0, 100, 20], [180, 255, 255]]]}\n" + TAIL,
        "x.yaml:3: stages[0].hsv_mask.ranges[0][1]: hue must be in 0..179",
    ),
    "saturation above 255": (
        "version: 1\nstages:\n  - hsv_mask:\n      ranges:\n"
        "        - [[0, 100, 20], [5, 256, 255]]\n" + TAIL,
        "x.yaml:5: stages[0].hsv_mask.ranges[0][1]: saturation must be in 0..255, got 256",
    ),
    "negative value bound": (
        "version: 1\nstages:\n  - hsv_mask: {ranges: [[[0, 100, -1], [5, 255, 255]]]}\n" + TAIL,
        "value must be in 0..255, got -1",
    ),
    "bound with two channels": (
        "version: 1\nstages:\n  - hsv_mask: {ranges: [[[0, 100], [5, 255, 255]]]}\n" + TAIL,
        "stages[0].hsv_mask.ranges[0][0]: must have at least 3 items",
    ),
    "unknown stage": (
        "version: 1\nstages:\n  - hsvmask: {}\n",
        "x.yaml:3: stages[0]: unknown stage 'hsvmask' (did you mean 'hsv_mask'?); valid stages: "
        + ", ".join(sorted(REGISTRY)),
    ),
    "unknown key": (
        HEAD + "  - morphology: {op: erode, iteration: 2}\n" + TAIL,
        "x.yaml:4: stages[1].morphology: unknown key 'iteration' (did you mean 'iterations'?); "
        "valid keys: op, kernel_px, shape, iterations",
    ),
    "bad choice": (
        HEAD + "  - contours: {keep: biggest}\n  - emit: {}\n",
        "stages[1].contours.keep: must be one of 'largest', 'top_k' or 'all' (got 'biggest')",
    ),
    "missing required": (
        HEAD + "  - morphology: {iterations: 2}\n" + TAIL,
        "x.yaml:4: stages[1].morphology.op: is required",
    ),
    "empty stages": ("version: 1\nstages: []\n", "x.yaml:2: stages: the pipeline has no stages"),
    "no stages key": ("version: 1\nname: x\n", "x.yaml:1: stages: the pipeline has no stages"),
    "empty file": ("", "x.yaml: the file is empty"),
    "only a comment": ("# nothing\n", "x.yaml: the file is empty"),
    "not a mapping": ("- emit\n", "a pipeline must be a mapping"),
    "invalid YAML": (HEAD.rstrip("}\n") + "\n", "x.yaml:4:1: invalid YAML:"),
    "tab indentation": ("version: 1\nstages:\n\t- emit\n", "x.yaml:3:1: invalid YAML:"),
    "duplicate key": ("version: 1\nversion: 1\nstages: [emit]\n", "x.yaml:2: duplicate key"),
    "recursive alias": ("version: 1\nstages: &a [*a]\n", "an alias refers to itself"),
    "no version": ("stages: [emit]\n", "missing `version`"),
    "future version": ("version: 2\nstages: [emit]\n", "x.yaml:1: version: unsupported version 2"),
    "float version": ("version: 1.0\nstages: [emit]\n", "unsupported version 1.0"),
    "unknown top-level key": ("version: 1\nsteps: []\n", "x.yaml:2: steps: unknown key"),
    "stage item with two names": (
        "version: 1\nstages:\n  - {contours: {}, emit: {}}\n", "x.yaml:3: stages[0]: each stage"
    ),
    "parameters not a mapping": (
        "version: 1\nstages:\n  - emit: obstacle\n", "stages[0].emit: parameters must be a mapping"
    ),
    "reads before written": (
        "version: 1\nstages:\n  - contours: {}\n  - emit: {}\n",
        "x.yaml:3: stages[0].contours: reads `mask`, which no earlier stage writes; "
        "put one of hsv_hysteresis, hsv_mask, intensity_mask before it",
    ),
    "nothing emitted": (HEAD + "  - contours: {}\n", "no stage writes detections"),
    "max below min area": (
        HEAD + "  - contours: {min_area_px: 50, max_area_px: 10}\n  - emit: {}\n",
        "stages[1].contours: max_area_px must not be below min_area_px",
    ),
    "saturation range reversed": (
        "version: 1\nstages:\n  - hsv_mask: {ranges: [[[0, 200, 20], [5, 100, 255]]]}\n" + TAIL,
        "lower saturation and value must not exceed the upper ones",
    ),
    "empty label": (HEAD + "  - contours: {}\n  - emit: {label: ''}\n", "stages[2].emit.label"),
}


@pytest.mark.parametrize("case", sorted(BAD), ids=sorted(BAD))
def test_bad_pipeline_is_refused_with_location(case: str) -> None:
    text, expected = BAD[case]
    with pytest.raises(PipelineError) as info:
        load_pipeline_text(text, filename="x.yaml", base_dir=Path("."))
    message = info.value.one_line()
    assert expected in message
    assert "\n" not in message


def test_bad_pipelines_exit_2_with_one_line(cli, tmp_path: Path) -> None:
    for case in ("negative iterations", "unknown stage", "invalid YAML", "empty stages"):
        path = tmp_path / "p.yaml"
        path.write_text(BAD[case][0])
        result = cli("validate", path)
        assert result.code == 2, case
        assert result.stdout == ""
        assert result.stderr.count("\n") == 1 and result.stderr.startswith("aerovis: error: ")
        assert "Traceback" not in result.stderr
        detect = cli("detect", "--pipeline", path, "does-not-matter.mp4")
        assert detect.code == 2 and detect.stdout == "", case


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


def test_shipped_pipelines_all_validate() -> None:
    shipped = shipped_pipelines()
    assert {"red-obstacle", "red-obstacle-paper"} <= set(shipped)
    for name, path in shipped.items():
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
