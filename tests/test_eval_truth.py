"""The shipped truth records are valid frame records and follow the renderers' truth."""

from __future__ import annotations

from pathlib import Path

import jsonschema
import pytest

from aerovis.schemas import load_schema

from conftest import SAMPLES, load_sample_script, read_jsonl

TRUTH_FILES = sorted((SAMPLES / "truth").glob("*.jsonl"))


def test_every_sample_has_truth_records() -> None:
    assert [p.name for p in TRUTH_FILES] == ["facades.jsonl", "images.jsonl",
                                             "red-obstacle.jsonl"]


@pytest.mark.parametrize("path", TRUTH_FILES, ids=lambda p: p.name)
def test_truth_records_follow_the_frame_record_schema(path: Path) -> None:
    validator = jsonschema.Draft202012Validator(load_schema())
    for record in read_jsonl(path):
        validator.validate(record)


def test_truth_records_are_what_the_converter_writes(tmp_path: Path) -> None:
    convert = load_sample_script("truth_records")
    for rows, shipped, source in convert.SHIPPED:
        fresh = tmp_path / shipped.name
        convert.convert(rows, fresh, source)
        assert read_jsonl(fresh) == read_jsonl(shipped), (
            f"{shipped} is stale: run python samples/truth_records.py")
