"""The report's plots, drawn with matplotlib's Agg backend (no display, no fonts fetched).

Each plot comes with the data it drew, which the page embeds beside the picture, so a reader
(or a test) can check the picture against the records. A plot with nothing to show (no
`area_m2` in a run without calibration) is left out, and the page says why.
"""

from __future__ import annotations

import io
from dataclasses import dataclass
from typing import Any

from aerovis.annotate.colours import label_colour
from aerovis.errors import UsageError
from aerovis.report.series import SourceSeries

_INSTALL = "pip install 'aerovis[report]'"


def load_pyplot() -> Any:
    """matplotlib's pyplot on the Agg backend; a usage error naming the pip command if the
    optional extra is not installed."""
    try:
        import matplotlib
    except ImportError:
        raise UsageError("aerovis report needs matplotlib, which is not installed",
                         f"install it with: {_INSTALL}") from None
    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as pyplot

    return pyplot


@dataclass
class Plot:
    """One rendered plot: a file-friendly name, a title, the PNG and the data it shows."""

    name: str
    title: str
    png: bytes
    data: dict[str, Any]


def _rgb(label: str) -> tuple[float, float, float]:
    """The label's overlay colour, darkened where it is too light to read on white."""
    blue, green, red = label_colour(label)
    luminance = (0.299 * red + 0.587 * green + 0.114 * blue) / 255
    shade = min(1.0, 0.62 / luminance) if luminance > 0 else 1.0
    return red / 255 * shade, green / 255 * shade, blue / 255 * shade


def _x_label(series: SourceSeries) -> str:
    return "time (s)" if series.time_axis == "t" else "frame"


def _png(pyplot: Any, figure: Any) -> bytes:
    buffer = io.BytesIO()
    figure.tight_layout()
    figure.savefig(buffer, format="png", dpi=100)
    pyplot.close(figure)
    return buffer.getvalue()


def render_plots(series: SourceSeries) -> tuple[list[Plot], list[str]]:
    """The plots of one source and notes on the ones left out."""
    pyplot = load_pyplot()
    plots: list[Plot] = []
    notes: list[str] = []
    for make in (_detections_over_time, _centre_over_time, _size_over_time,
                 _metric_histogram, _confidence_histogram):
        plot, note = make(pyplot, series)
        if plot is not None:
            plots.append(plot)
        if note:
            notes.append(note)
    return plots, notes


def _detections_over_time(pyplot: Any, series: SourceSeries) -> tuple[Plot | None, str]:
    labels = sorted(series.detections_per_label)
    xs = [x for x, _ in series.per_frame]
    counts = {label: [c.get(label, 0) for _, c in series.per_frame] for label in labels}
    figure, axes = pyplot.subplots(figsize=(9, 2.8))
    for label in labels:
        axes.step(xs, counts[label], where="post", color=_rgb(label), label=label, linewidth=1.2)
    if not labels:
        axes.step(xs, [0] * len(xs), where="post", color="grey", label="(none)")
    axes.set_xlabel(_x_label(series))
    axes.set_ylabel("detections")
    axes.yaxis.get_major_locator().set_params(integer=True)
    axes.legend(loc="upper right", fontsize="small")
    data = {"x": xs, "counts": counts}
    return Plot("detections", "Detections per frame", _png(pyplot, figure), data), ""


def _centre_over_time(pyplot: Any, series: SourceSeries) -> tuple[Plot | None, str]:
    labels = [label for label in sorted(series.labels) if series.labels[label].center_x]
    if not labels:
        return None, "no detection has a centre: no centre plot"
    figure, (top, bottom) = pyplot.subplots(2, 1, figsize=(9, 4.2), sharex=True)
    data: dict[str, Any] = {}
    for label in labels:
        values = series.labels[label]
        colour = _rgb(label)
        top.scatter(*zip(*values.center_x, strict=True), s=6, color=colour, label=label)
        bottom.scatter(*zip(*values.center_y, strict=True), s=6, color=colour, label=label)
        data[label] = {"center_x": values.center_x, "center_y": values.center_y}
    top.set_ylabel("centre x (px)")
    bottom.set_ylabel("centre y (px)")
    bottom.invert_yaxis()  # image rows grow downwards
    bottom.set_xlabel(_x_label(series))
    top.legend(loc="upper right", fontsize="small")
    return Plot("centre", "Centre x and y over time", _png(pyplot, figure), data), ""


def _size_over_time(pyplot: Any, series: SourceSeries) -> tuple[Plot | None, str]:
    labels = [label for label in sorted(series.labels) if series.labels[label].area_px]
    if not labels:
        return None, "no detection has an area: no size plot"
    with_radius = [label for label in labels if series.labels[label].radius_px]
    rows = 2 if with_radius else 1
    figure, axes = pyplot.subplots(rows, 1, figsize=(9, 2.3 * rows + 0.5), sharex=True,
                                   squeeze=False)
    area_axes = axes[-1][0]
    data: dict[str, Any] = {}
    for label in labels:
        values = series.labels[label]
        area_axes.scatter(*zip(*values.area_px, strict=True), s=6, color=_rgb(label),
                          label=label)
        data[label] = {"area_px": values.area_px, "radius_px": values.radius_px}
        if values.radius_px:
            axes[0][0].scatter(*zip(*values.radius_px, strict=True), s=6, color=_rgb(label),
                               label=label)
    if with_radius:
        axes[0][0].set_ylabel("radius (px)")
    area_axes.set_ylabel("area (px²)")
    area_axes.set_xlabel(_x_label(series))
    axes[0][0].legend(loc="upper right", fontsize="small")
    title = "Radius and area over time" if with_radius else "Area over time"
    return Plot("size", title, _png(pyplot, figure), data), ""


def _histogram(pyplot: Any, values_of: dict[str, list[float]], x_label: str, name: str,
               title: str) -> Plot:
    figure, axes = pyplot.subplots(figsize=(6, 2.8))
    labels = sorted(values_of)
    everything = [v for label in labels for v in values_of[label]]
    low, high = min(everything), max(everything)
    if high == low:
        low, high = low - 0.5, high + 0.5
    bins = min(30, max(5, len(everything) // 4))
    edges = [low + (high - low) * i / bins for i in range(bins)] + [high]  # max included
    axes.hist([values_of[label] for label in labels], bins=edges, stacked=True,
              color=[_rgb(label) for label in labels], label=labels)
    axes.set_xlabel(x_label)
    axes.set_ylabel("detections")
    axes.legend(loc="upper right", fontsize="small")
    data = {"edges": edges, "values": {label: values_of[label] for label in labels}}
    return Plot(name, title, _png(pyplot, figure), data)


def _metric_histogram(pyplot: Any, series: SourceSeries) -> tuple[Plot | None, str]:
    values = {k: v.area_m2 for k, v in series.labels.items() if v.area_m2}
    if not values:
        return None, "no area_m2 in these records (run detect with a calibration and a distance)"
    return _histogram(pyplot, values, "area (m²)", "area_m2", "Metric area"), ""


def _confidence_histogram(pyplot: Any, series: SourceSeries) -> tuple[Plot | None, str]:
    values = {k: v.confidence for k, v in series.labels.items() if v.confidence}
    if not values:
        return None, "no confidence in these records (a detector stage gives one)"
    return _histogram(pyplot, values, "confidence", "confidence", "Confidence"), ""
