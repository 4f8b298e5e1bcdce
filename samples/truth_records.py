"""Convert the renderers' ground truth into aerovis frame records, for `aerovis eval`.

The renderers write truth in their own rows (`present`, `center`, `bbox` for the obstacles;
`objects` with outlines and `area_m2` for the facades). `aerovis eval` and `aerovis tune` read
truth in the same record format that `aerovis detect` writes (schema frame-record.v1):
`source`, `frame`, `t` and `detections[]` with `label`, `bbox`, `center`, `area_px` and, for
the facades, `area_m2`. Sources are written relative to samples/ (`red-obstacle.mp4`,
`images/01-disc-near.png`) so that they match a run's `samples/...` paths by their ending.

    python samples/truth_records.py                 # rewrite samples/truth/*.jsonl
    python samples/truth_records.py ROWS.jsonl OUT.jsonl [--source NAME] [--label obstacle]

Run it again after re-rendering (tests/test_eval_truth.py checks that the shipped records
follow the renderers' truth).
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import Any

SAMPLES = Path(__file__).resolve().parent
TRUTH = SAMPLES / "truth"
Row = dict[str, Any]


def _polygon_area(points: list[list[float]]) -> float:
    """Shoelace area of an outline, square pixels."""
    twice = sum(x0 * y1 - x1 * y0
                for (x0, y0), (x1, y1) in zip(points, points[1:] + points[:1], strict=True))
    return abs(twice) / 2.0


def _obstacle(row: Row, label: str) -> Row:
    """One truth obstacle; its pixel area is the box's, or the inscribed ellipse's for a disc."""
    x, y, w, h = (int(v) for v in row["bbox"])
    area = math.pi / 4 * w * h if row.get("shape") == "disc" else float(w * h)
    return {"label": label, "bbox": [x, y, w, h],
            "center": [round(float(v), 2) for v in row["center"]], "area_px": round(area, 1)}


def _opening(obj: Row) -> Row:
    """One truth window or hole of a facade, with its outline's area and its metric area."""
    x, y, w, h = (int(v) for v in obj["bbox"])
    return {"label": obj["label"], "bbox": [x, y, w, h],
            "center": [round(float(v), 2) for v in obj["centroid"]],
            "area_px": round(_polygon_area(obj["polygon"]), 1),
            "area_m2": round(float(obj["area_m2"]), 4)}


def to_record(row: Row, source: str | None, label: str) -> Row:
    """A renderer's truth row as a frame record."""
    name = source if source is not None else row["file"]
    t = row.get("t")
    record: Row = {"source": name, "frame": int(row.get("frame", 0)),
                   "t": None if t is None else round(float(t), 3)}
    if "objects" in row:
        record["detections"] = [_opening(o) for o in row["objects"]]
    else:
        record["detections"] = [_obstacle(row, label)] if row.get("present") else []
    return record


def convert(rows_path: Path, out: Path, source: str | None = None,
            label: str = "obstacle") -> int:
    """Write `out` from the renderer's rows; returns the number of records."""
    rows = [json.loads(line) for line in rows_path.read_text().splitlines() if line.strip()]
    records = [to_record(row, source, label) for row in rows]
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text("".join(json.dumps(r) + "\n" for r in records))
    return len(records)


#: The shipped truth files: (renderer rows, record file, source name for a single clip).
SHIPPED: list[tuple[Path, Path, str | None]] = [
    (SAMPLES / "red-obstacle.truth.jsonl", TRUTH / "red-obstacle.jsonl", "red-obstacle.mp4"),
    (SAMPLES / "images.truth.jsonl", TRUTH / "images.jsonl", None),
    (SAMPLES / "facades" / "truth.jsonl", TRUTH / "facades.jsonl", None),
]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument("rows", nargs="?", type=Path, help="a renderer's truth rows")
    parser.add_argument("out", nargs="?", type=Path, help="the frame records to write")
    parser.add_argument("--source", help="source name for rows of one clip (no `file` key)")
    parser.add_argument("--label", default="obstacle", help="label of the obstacle rows")
    args = parser.parse_args()
    jobs = [(args.rows, args.out, args.source)] if args.rows else SHIPPED
    if args.rows and not args.out:
        parser.error("give the output file after the rows")
    for rows, out, source in jobs:
        count = convert(rows, out, source, args.label)
        print(f"{out}: {count} records")


if __name__ == "__main__":
    main()
