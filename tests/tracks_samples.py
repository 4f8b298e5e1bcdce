"""The multi-obstacle clips the tracking tests score: the shipped samples and held-out seeds
rendered once per test session (never the seeds the parameters were chosen on)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from conftest import SAMPLES, load_sample_script, read_jsonl

#: Shipped samples (rendered by `python samples/render_tracks.py`).
SHIPPED = {
    "crossing": SAMPLES / "tracks-crossing.mp4",
    "approach": SAMPLES / "tracks-approach.mp4",
}
#: Held-out seeds rendered by the tests.
HELD_OUT = {"crossing": (31,), "approach": (41, 42)}


def truth_of(clip: Path) -> list[dict[str, Any]]:
    return read_jsonl(clip.with_suffix(".truth.jsonl"))


def render_held_out(folder: Path, kind: str) -> list[Path]:
    """Render the held-out clips of one kind into `folder` (only the kind a test scores: each
    clip takes most of a minute to render)."""
    module = load_sample_script("render_tracks")
    clips = []
    for seed in HELD_OUT[kind]:
        clip = folder / f"tracks-{kind}-{seed}.mp4"
        rows = module.render_clip(clip, module.make_plan(kind, seed))
        module.render.write_jsonl(clip.with_suffix(".truth.jsonl"), rows)
        clips.append(clip)
    return clips
