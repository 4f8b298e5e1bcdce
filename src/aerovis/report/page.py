"""The report as one HTML file: inline style, images embedded as data URIs, no script that
runs and nothing fetched, so it opens offline, attaches to a ticket and archives as is.

Each plot's data is embedded beside it as JSON (`<script type="application/json">`, which
browsers do not execute), so the numbers behind a picture can be read back.
"""

from __future__ import annotations

import base64
import html
import json
from dataclasses import dataclass, field
from typing import Any

from aerovis import __version__
from aerovis.annotate.colours import label_colour
from aerovis.report.contact import Thumbnail
from aerovis.report.plots import Plot
from aerovis.report.series import SourceSeries

_STYLE = """
body { font: 14px/1.45 system-ui, sans-serif; margin: 24px auto; max-width: 1100px;
       color: #1d2430; background: #fafbfc; padding: 0 16px; }
h1 { font-size: 22px; margin-bottom: 4px; } h2 { font-size: 18px; margin-top: 32px;
     border-bottom: 1px solid #d4d9e0; padding-bottom: 4px; word-break: break-all; }
table { border-collapse: collapse; margin: 8px 0 16px; }
th, td { border: 1px solid #d4d9e0; padding: 4px 10px; text-align: right; }
th:first-child, td:first-child { text-align: left; }
.swatch { display: inline-block; width: 11px; height: 11px; margin-right: 6px;
          border-radius: 2px; vertical-align: -1px; }
figure { margin: 12px 0; } figure img { max-width: 100%; border: 1px solid #d4d9e0; }
figcaption { color: #566; font-size: 13px; }
.notes { color: #566; font-size: 13px; }
.sheet { display: grid; grid-template-columns: repeat(auto-fill, minmax(240px, 1fr));
         gap: 10px; }
.sheet figure { margin: 0; } .sheet img { width: 100%; }
"""


@dataclass
class SourceSection:
    """What the page shows for one source."""

    series: SourceSeries
    plots: list[Plot]
    notes: list[str]
    thumbnails: list[Thumbnail] = field(default_factory=list)


def _esc(value: Any) -> str:
    return html.escape(str(value), quote=True)


def _data_uri(kind: str, payload: bytes) -> str:
    return f"data:{kind};base64,{base64.b64encode(payload).decode('ascii')}"


def _json_block(kind: str, key: str, data: Any) -> str:
    text = json.dumps(data, separators=(",", ":")).replace("</", "<\\/")
    return (f'<script type="application/json" class="{kind}" data-key="{_esc(key)}">'
            f"{text}</script>")


def _swatch(label: str) -> str:
    blue, green, red = label_colour(label)
    return f'<span class="swatch" style="background:#{red:02x}{green:02x}{blue:02x}"></span>'


def render_page(title: str, sections: list[SourceSection], thumbnails_limit: int | None) -> str:
    """The whole HTML document."""
    total_frames = sum(s.series.frames for s in sections)
    total_detections = sum(sum(s.series.detections_per_label.values()) for s in sections)
    parts = [
        "<!DOCTYPE html>", '<html lang="en"><head><meta charset="utf-8">',
        '<meta name="viewport" content="width=device-width, initial-scale=1">',
        f"<title>{_esc(title)}</title><style>{_STYLE}</style></head><body>",
        f"<h1>{_esc(title)}</h1>",
        f'<p class="notes">aerovis {__version__}: {len(sections)} source(s), {total_frames} '
        f"frames, {total_detections} detections.</p>",
    ]
    for number, section in enumerate(sections):
        parts.append(_section(number, section, thumbnails_limit))
    parts.append("</body></html>")
    return "\n".join(parts) + "\n"


def _section(number: int, section: SourceSection, thumbnails_limit: int | None) -> str:
    series = section.series
    key = f"source-{number}"
    span = f"{series.span_s:.3f} s" if series.span_s is not None else "(no times)"
    parts = [
        f'<section id="{key}" data-source="{_esc(series.source)}">',
        f"<h2>{_esc(series.source)}</h2>",
        '<table class="frames"><tr><th>frames</th><th>with detections</th><th>first frame</th>'
        f"<th>last frame</th><th>time span</th></tr><tr><td>{series.frames}</td>"
        f"<td>{series.frames_with_detections}</td><td>{series.first_frame}</td>"
        f"<td>{series.last_frame}</td><td>{span}</td></tr></table>",
        '<table class="labels"><tr><th>label</th><th>detections</th><th>frames</th></tr>',
    ]
    for label in sorted(series.detections_per_label):
        parts.append(f'<tr data-label="{_esc(label)}"><td>{_swatch(label)}{_esc(label)}</td>'
                     f"<td>{series.detections_per_label[label]}</td>"
                     f"<td>{series.frames_per_label[label]}</td></tr>")
    if not series.detections_per_label:
        parts.append('<tr><td colspan="3">no detections</td></tr>')
    parts.append("</table>")
    for plot in section.plots:
        parts.append(
            f'<figure class="plot" data-plot="{plot.name}"><img alt="{_esc(plot.title)}" '
            f'src="{_data_uri("image/png", plot.png)}"><figcaption>{_esc(plot.title)}'
            f"</figcaption>{_json_block('plot-data', f'{key}/{plot.name}', plot.data)}</figure>")
    if section.notes:
        parts.append('<ul class="notes">' + "".join(f"<li>{_esc(n)}</li>"
                                                     for n in section.notes) + "</ul>")
    if thumbnails_limit is not None:
        parts.append(_sheet(section.thumbnails, thumbnails_limit))
    parts.append("</section>")
    return "\n".join(parts)


def _sheet(thumbnails: list[Thumbnail], limit: int) -> str:
    if not thumbnails:
        return '<p class="notes">No frame of this source with detections was read.</p>'
    parts = [f"<h3>Frames with detections ({len(thumbnails)}, at most {limit}, evenly spread)"
             '</h3><div class="sheet">']
    for thumb in thumbnails:
        when = f", t {thumb.t:.3f} s" if isinstance(thumb.t, int | float) else ""
        caption = f"frame {thumb.frame}{when}: {', '.join(thumb.labels)}"
        parts.append(f'<figure class="thumb" data-frame="{thumb.frame}"><img alt="{_esc(caption)}"'
                     f' width="{thumb.size[0]}" height="{thumb.size[1]}" '
                     f'src="{_data_uri("image/jpeg", thumb.jpeg)}"><figcaption>{_esc(caption)}'
                     "</figcaption></figure>")
    parts.append("</div>")
    return "\n".join(parts)
