"""A one-page report as a small document, written as Markdown and as one HTML page.

The demo builds a :class:`Report` once (sections of paragraphs, tables and figure rows)
and writes it twice: :meth:`Report.to_markdown` (images referenced by relative path) and
:meth:`Report.to_html` (one self-contained page: images embedded as base64 data URIs).

Table cells are plain strings or :class:`Pair` s, "ours beside the paper's": Markdown
writes a pair as ``ours (paper)``, HTML as the bold figure with the paper's in grey.
Paragraph text knows two inline marks, ``**bold**`` and ```code```.
"""

from __future__ import annotations

import base64
import html
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

__all__ = [
    "PAPER_TABLE4",
    "Bullets",
    "Figure",
    "Figures",
    "KeyFigures",
    "Pair",
    "Paragraph",
    "Report",
    "Row",
    "Section",
    "Table",
    "build_report",
    "summary_figures",
]


@dataclass(frozen=True)
class Pair:
    """One table cell holding our figure and the paper's (already formatted; "-" if none)."""

    ours: str
    paper: str


Cell = str | Pair


@dataclass
class Paragraph:
    """A paragraph of text with ``**bold**`` and ```code``` marks."""

    text: str


@dataclass
class Table:
    """A table: header strings, rows of cells; ``emphasis`` = indices of rows set in bold."""

    header: list[str]
    rows: list[list[Cell]]
    caption: str = ""
    emphasis: tuple[int, ...] = ()


@dataclass
class Figure:
    """An image file (path relative to the report's folder) with a caption.

    ``width``: display width in CSS pixels (None: natural size up to the column);
    ``pixelated``: scale without smoothing (small raster maps).
    """

    path: str
    caption: str
    width: int | None = None
    pixelated: bool = False


@dataclass
class Figures:
    """A row of figures, wrapped to the page width."""

    items: list[Figure]


@dataclass
class Bullets:
    """A bulleted list; items know the same marks as a paragraph."""

    items: list[str]


@dataclass
class KeyFigures:
    """Headline figures: (label, ours, paper's or "-"); cards in HTML, a table in Markdown."""

    items: list[tuple[str, str, str]]


@dataclass
class Row:
    """Blocks side by side in HTML (one after the other in Markdown)."""

    blocks: list[Paragraph | Table | Figures]


Block = Paragraph | Bullets | Table | Figures | KeyFigures | Row


@dataclass
class Section:
    """A titled section of blocks."""

    title: str
    blocks: list[Block] = field(default_factory=list)


@dataclass
class Report:
    """The whole page: a title, a lead paragraph, sections."""

    title: str
    lead: str = ""
    sections: list[Section] = field(default_factory=list)

    def figures(self) -> list[Figure]:
        """Every figure of the report, in order."""
        return [
            f for s in self.sections for b in s.blocks if isinstance(b, Figures) for f in b.items
        ]

    # markdown ---------------------------------------------------------------------------
    def to_markdown(self) -> str:
        """GitHub-flavoured Markdown; images by relative path."""
        lines = [f"# {self.title}", ""]
        if self.lead:
            lines += [self.lead, ""]
        for s in self.sections:
            lines += [f"## {s.title}", ""]
            for b in s.blocks:
                lines += [*_block_markdown(b), ""]
        return "\n".join(lines).rstrip() + "\n"

    # html -------------------------------------------------------------------------------
    def to_html(self, base_dir: str | Path) -> str:
        """One self-contained HTML page; images under ``base_dir`` embedded as data URIs."""
        base = Path(base_dir)
        toc = "".join(
            f'<a href="#s{k}">{html.escape(s.title)}</a>' for k, s in enumerate(self.sections)
        )
        body = [
            f"<header><h1>{html.escape(self.title)}</h1>",
            f'<p class="lead">{_inline_html(self.lead)}</p>' if self.lead else "",
            f"<nav>{toc}</nav></header>",
        ]
        for k, s in enumerate(self.sections):
            body.append(f'<section id="s{k}"><h2>{html.escape(s.title)}</h2>')
            body += [_block_html(b, base) for b in s.blocks]
            body.append("</section>")
        return (
            '<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
            '<meta name="viewport" content="width=device-width, initial-scale=1">'
            f"<title>{html.escape(self.title)}</title><style>{_CSS}</style></head>"
            "<body><main>" + "\n".join(body) + "</main></body></html>\n"
        )


def _cell_markdown(c: Cell) -> str:
    return f"{c.ours} ({c.paper})" if isinstance(c, Pair) else c


def _block_markdown(b: Block) -> list[str]:
    if isinstance(b, Row):
        return [line for inner in b.blocks for line in [*_block_markdown(inner), ""]][:-1]
    if isinstance(b, KeyFigures):
        rows: list[list[Cell]] = [[label, ours, paper] for label, ours, paper in b.items]
        return _block_markdown(Table(["", "ours", "paper"], rows))
    if isinstance(b, Paragraph):
        return [b.text]
    if isinstance(b, Bullets):
        return [f"- {item}" for item in b.items]
    if isinstance(b, Table):
        out = ["| " + " | ".join(b.header) + " |", "|" + "---|" * len(b.header)]
        for k, row in enumerate(b.rows):
            cells = [_cell_markdown(c) for c in row]
            if k in b.emphasis:
                cells = [f"**{c}**" if c else c for c in cells]
            out.append("| " + " | ".join(cells) + " |")
        if b.caption:
            out += ["", f"*{b.caption}*"]
        return out
    return [f"![{f.caption}]({f.path})  \n*{f.caption}*\n" for f in b.items]


def _inline_html(text: str) -> str:
    out = html.escape(text, quote=False)
    out = re.sub(r"`([^`]+)`", r"<code>\1</code>", out)
    return re.sub(r"\*\*([^*]+)\*\*", r"<b>\1</b>", out)


def _cell_html(c: Cell, tag: str) -> str:
    if isinstance(c, Pair):
        inner = f'<span class="ours">{html.escape(c.ours)}</span>'
        if c.paper != "-":
            inner += f' <span class="paper">{html.escape(c.paper)}</span>'
        return f'<{tag} class="num">{inner}</{tag}>'
    numeric = bool(re.fullmatch(r"[-+]?[\d.,]+\s*%?|-", c.strip())) if c else False
    return f"<{tag}{' class=num' if numeric else ''}>{_inline_html(c)}</{tag}>"


def _data_uri(path: Path) -> str:
    mime = {".png": "image/png", ".gif": "image/gif", ".jpg": "image/jpeg", ".svg": "image/svg+xml"}
    kind = mime.get(path.suffix.lower(), "application/octet-stream")
    return f"data:{kind};base64," + base64.b64encode(path.read_bytes()).decode("ascii")


def _block_html(b: Block, base: Path) -> str:
    if isinstance(b, Row):
        return '<div class="row">' + "".join(_block_html(x, base) for x in b.blocks) + "</div>"
    if isinstance(b, KeyFigures):
        cards = "".join(
            f'<div class="card"><div class="v">{html.escape(ours)}</div>'
            f'<div class="k">{html.escape(label)}</div>'
            + (f'<div class="p">paper {html.escape(paper)}</div>' if paper != "-" else "")
            + "</div>"
            for label, ours, paper in b.items
        )
        return f'<div class="cards">{cards}</div>'
    if isinstance(b, Paragraph):
        return f"<p>{_inline_html(b.text)}</p>"
    if isinstance(b, Bullets):
        return "<ul>" + "".join(f"<li>{_inline_html(i)}</li>" for i in b.items) + "</ul>"
    if isinstance(b, Table):
        head = "".join(f"<th>{_inline_html(h)}</th>" for h in b.header)
        rows = []
        for k, row in enumerate(b.rows):
            cls = ' class="em"' if k in b.emphasis else ""
            rows.append(f"<tr{cls}>" + "".join(_cell_html(c, "td") for c in row) + "</tr>")
        cap = f"<caption>{_inline_html(b.caption)}</caption>" if b.caption else ""
        return (
            f'<div class="tw"><table>{cap}<thead><tr>{head}</tr></thead>'
            f"<tbody>{''.join(rows)}</tbody></table></div>"
        )
    items = []
    for f in b.items:
        path = base / f.path
        style = []
        if f.width:
            style.append(f"width:{f.width}px")
        if f.pixelated:
            style.append("image-rendering:pixelated")
        src = _data_uri(path) if path.is_file() else html.escape(f.path)
        items.append(
            f'<figure><img src="{src}" alt="{html.escape(f.caption)}" '
            f'data-file="{html.escape(f.path)}" style="{";".join(style)}">'
            f"<figcaption>{_inline_html(f.caption)}</figcaption></figure>"
        )
    return f'<div class="figs">{"".join(items)}</div>'


_CSS = """
:root{--fg:#1d2430;--muted:#6b7480;--line:#e3e6ea;--band:#f6f7f9;--accent:#1f6feb}
*{box-sizing:border-box}
body{margin:0;background:#eef1f4;color:var(--fg);
font:15px/1.5 -apple-system,"Segoe UI",Roboto,"Helvetica Neue",Arial,sans-serif}
main{max-width:1360px;margin:0 auto;padding:24px 32px 48px;background:#fff;min-height:100vh}
header{border-bottom:3px solid var(--accent);margin-bottom:12px;padding-bottom:8px}
h1{font-size:28px;margin:4px 0 6px}
h2{font-size:20px;margin:28px 0 10px;padding-bottom:4px;border-bottom:1px solid var(--line)}
.lead{font-size:16px;color:#39424e;margin:4px 0 10px}
nav a{display:inline-block;margin:0 14px 4px 0;color:var(--accent);text-decoration:none;
font-size:13px}
code{font:13px/1.3 ui-monospace,SFMono-Regular,Menlo,Consolas,monospace;background:var(--band);
padding:1px 4px;border-radius:3px}
.tw{overflow-x:auto;margin:8px 0 14px}
table{border-collapse:collapse;font-size:13.5px;min-width:50%}
caption{caption-side:bottom;text-align:left;color:var(--muted);font-size:12.5px;padding-top:6px}
th{background:#27313f;color:#fff;font-weight:600;text-align:left;padding:6px 10px;white-space:nowrap}
td{padding:4px 10px;border-bottom:1px solid var(--line)}
tbody tr:nth-child(even){background:var(--band)}
tr.em td{font-weight:700;border-top:2px solid #9aa3ad}
td.num{text-align:right;font-variant-numeric:tabular-nums;white-space:nowrap}
.ours{font-weight:600}
.paper{color:var(--muted);font-size:12px;font-weight:400}
.paper::before{content:"("}.paper::after{content:")"}
.figs{display:flex;flex-wrap:wrap;gap:16px;align-items:flex-start;margin:8px 0 12px}
figure{margin:0;max-width:100%}
figure img{display:block;max-width:100%;border:1px solid var(--line);border-radius:4px;
background:#111}
.row{display:flex;flex-wrap:wrap;gap:24px;align-items:flex-start}
.row .tw{margin-top:0}
.cards{display:grid;grid-template-columns:repeat(auto-fill,minmax(132px,1fr));gap:10px;
margin:14px 0 6px}
.card{background:var(--band);border-left:4px solid var(--accent);padding:8px 12px;
border-radius:4px}
.card .v{font-size:20px;font-weight:700;font-variant-numeric:tabular-nums;white-space:nowrap}
.card .k{font-size:12.5px;color:#39424e}
.card .p{font-size:12px;color:var(--muted)}
ul{margin:6px 0 10px;padding-left:22px}li{margin:3px 0}
figcaption{font-size:12.5px;color:var(--muted);margin-top:4px;max-width:640px}
"""


# --------------------------------------------------------------------------- the demo's page
# Paper, Table 4 (seconds): PointCloud2 -> array, filtering, BEV building, prediction,
# data aggregation.
PAPER_TABLE4: dict[str, float] = {
    "pointcloud2_to_array": 0.1485,
    "filtering": 0.0009,
    "bev": 0.0090,
    "prediction": 0.0406,
    "aggregation": 0.0015,
}
_TABLE4_NAMES = {
    "pointcloud2_to_array": "PointCloud2 msg -> array",
    "filtering": "Points filtering",
    "bev": "BEV building",
    "prediction": "Prediction (network + decoding)",
    "aggregation": "Data aggregation (map builder cycle)",
}


def _f(v: Any, fmt: str = "{:.2f}", scale: float = 1.0) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "-"
    return fmt.format(scale * float(v))


def _table1(ev: Any) -> list[Block]:
    """The paper's Table 1 layout: per-pixel segmentation and AP@0.5, then the mAPs."""
    from coopmap.classes import CLASSES
    from coopmap.evaluate import PAPER_MAP, PAPER_TABLE1
    from coopmap.metrics.detection import THRESHOLDS_0_1_TO_0_9, THRESHOLDS_0_5_TO_0_95

    seg, det = ev.segmentation, ev.detection
    ap = det.ap_at(0.5, "paper")
    ap_std = det.ap_at(0.5, "standard")
    pct = "{:.2f}"
    rows: list[list[Cell]] = []
    for k, name, label in [(0, "background", "0: Background")] + [
        (c.id + 1, c.name, f"{c.id + 1}: {c.display}") for c in CLASSES
    ]:
        ref = PAPER_TABLE1[name]
        ap_cells: list[Cell] = (
            [Pair("-", _f(ref[3], pct, 100)), "-", "-"]
            if k == 0
            else [
                Pair(_f(ap[k - 1], pct, 100), _f(ref[3], pct, 100)),
                _f(ap_std[k - 1], pct, 100),
                str(int(det.n_gt[k - 1])),
            ]
        )
        rows.append(
            [
                label,
                Pair(_f(seg.precision[k], pct, 100), _f(ref[0], pct, 100)),
                Pair(_f(seg.recall[k], pct, 100), _f(ref[1], pct, 100)),
                Pair(_f(seg.iou[k], pct, 100), _f(ref[2], pct, 100)),
                *ap_cells,
            ]
        )
    ref = PAPER_TABLE1["total_without_background"]
    rows.append(
        [
            "Total w/o background",
            Pair(_f(seg.mean_precision_without_background, pct, 100), _f(ref[0], pct, 100)),
            Pair(_f(seg.mean_recall_without_background, pct, 100), _f(ref[1], pct, 100)),
            Pair(_f(seg.miou_without_background, pct, 100), _f(ref[2], pct, 100)),
            Pair(_f(det.map("paper"), pct, 100), _f(ref[3], pct, 100)),
            _f(det.map("standard"), pct, 100),
            str(int(det.n_gt.sum())),
        ]
    )
    header = [
        "Class",
        "Precision (%)",
        "Recall (%)",
        "IoU (%)",
        "AP@0.5 (%)",
        "AP@0.5 standard (%)",
        "GT boxes",
    ]
    maps: list[list[Cell]] = [
        [
            key,
            Pair(_f(det.map("paper", ths), pct, 100), _f(PAPER_MAP[key], pct, 100)),
            _f(det.map("standard", ths), pct, 100),
        ]
        for key, ths in (
            ("map@0.5", (0.5,)),
            ("map@0.1:0.9", THRESHOLDS_0_1_TO_0_9),
            ("map@0.5:0.95", THRESHOLDS_0_5_TO_0_95),
        )
    ]
    grid = seg.grid
    return [
        Paragraph(
            f"{ev.n_samples} fresh synthetic test scans, generated in-process from test scenes "
            "the training never saw. Segmentation per pixel on the "
            f"{grid[0]} x {grid[1]} output grid (labels reduced by majority vote), averaged over "
            "scans; boxes by exact BEV-footprint IoU. Each cell: **ours** (paper's). AP and mAP "
            "by the paper's protocol (raw precision-recall curve, classes with AP 0 left out of "
            "the mean); the standard column is the VOC/DOTA rule for comparison."
        ),
        Row(
            [
                Table(header, rows, emphasis=(len(rows) - 1,)),
                Table(
                    ["mAP", "paper protocol (%)", "standard protocol (%)"],
                    maps,
                    caption="mAP over IoU thresholds: 0.5; 0.1 to 0.9 in steps of 0.1; "
                    "0.5 to 0.95 in steps of 0.05.",
                ),
            ]
        ),
    ]


def _table3(m: dict[str, Any]) -> list[Block]:
    """The paper's Table 3 layout (merged map and localisation), then tracking."""
    from coopmap.classes import CLASSES
    from coopmap.scenario.report import PAPER_TABLE3, PAPER_TABLE3_TOTAL

    fmts = ("{:.2f}", "{:.2f}", "{:.2f}", "{:.4f}", "{:.4f}", "{:.3f}")
    seg_pc, loc_pc = m["map"]["per_class"], m["localization"]["per_class"]
    rows: list[list[Cell]] = []
    for c in CLASSES:
        s, lo = seg_pc.get(c.name), loc_pc.get(c.name)
        if s is None and lo is None:
            continue  # not in this scenario
        ours = [100 * s[k] if s else None for k in ("precision", "recall", "iou")]
        ours += [lo[k] if lo else None for k in ("x_err", "y_err", "yaw_err")]
        paper = PAPER_TABLE3[c.name]
        rows.append(
            [f"{c.id}: {c.display}"]
            + [
                Pair(_f(o, fmts[k]), "-" if paper is None else _f(paper[k], fmts[k]))
                for k, o in enumerate(ours)
            ]
        )
    mp, loc = m["map"], m["localization"]
    total = [100 * mp["mean_precision"], 100 * mp["mean_recall"], 100 * mp["mean_iou"]]
    total += [loc["x_err"], loc["y_err"], loc["yaw_err"]]
    rows.append(
        ["Total"]
        + [Pair(_f(o, fmts[k]), _f(PAPER_TABLE3_TOTAL[k], fmts[k])) for k, o in enumerate(total)]
    )
    blocks: list[Block] = [
        Paragraph(
            f"Scenario `{m['scenario']}`: {m['duration_s']:g} s simulated ({m['ticks']} ticks at "
            f"10 Hz), robots {', '.join(m['robots'])}, detections from the network. The fused "
            "map is scored per pixel against the ground-truth map (full footprints) on "
            f"{m['map']['snapshots']} snapshots after a {1.0:g} s warm-up; localisation errors "
            "are mean absolute errors of the matched instances (yaw of symmetric classes "
            "modulo pi). Each cell: **ours** (paper's); the paper's figures cover its "
            "scenarios 1 and 2 together, this run only the classes of its scenario. "
            "RB-Kairos is the detection robots' class and is not scored, as in the paper."
        ),
        Table(
            [
                "Class",
                "Precision (%)",
                "Recall (%)",
                "IoU (%)",
                "X error (m)",
                "Y error (m)",
                "Yaw error (rad)",
            ],
            rows,
            emphasis=(len(rows) - 1,),
        ),
    ]
    trk = m.get("tracking") or {}
    if trk:
        blocks.append(
            Table(
                [
                    "Tracking",
                    "ID switches",
                    "MOTA",
                    "IDF1",
                    "MOTP (m)",
                    "Precision",
                    "Recall",
                    "Fragmentations",
                ],
                [
                    [
                        "ours (motmetrics)",
                        str(trk["id_switches"]),
                        _f(trk["mota"], "{:.3f}"),
                        _f(trk["idf1"], "{:.3f}"),
                        _f(trk["motp"], "{:.3f}"),
                        _f(trk["precision"], "{:.3f}"),
                        _f(trk["recall"], "{:.3f}"),
                        str(trk["fragmentations"]),
                    ]
                ],
                caption="The paper reports no tracking scores; it states that the object that "
                "leaves every robot's view is re-identified with its old id. Objects count "
                "from the first tick some robot saw them.",
            )
        )
    return blocks


def _instance_table(rows: list[dict[str, Any]], limit: int = 24) -> list[Block]:
    """The map builder's instance table at the last tick (also ``instances.csv``)."""
    body: list[list[Cell]] = [
        [
            str(r["id"]),
            str(r["class"]),
            f"{r['x']:.2f}",
            f"{r['y']:.2f}",
            f"{r['yaw']:.2f}",
            f"{math.hypot(float(r['vx']), float(r['vy'])):.2f}",
            f"{float(r['confidence']):.2f}",
            str(r["seen_by"]) or "-",
            str(r["state"]),
            str(r["hits"]),
        ]
        for r in rows[:limit]
    ]
    more = f" (first {limit} of {len(rows)})" if len(rows) > limit else ""
    return [
        Table(
            [
                "id",
                "class",
                "x (m)",
                "y (m)",
                "yaw (rad)",
                "speed (m/s)",
                "confidence",
                "seen by",
                "state",
                "hits",
            ],
            body,
            caption=f"The instance table at the last tick{more}, map frame; the detection "
            "robots are instances too (their own poses). All rows: instances.csv.",
        )
    ]


def _table4(stages: dict[str, float], ros: bool) -> list[Block]:
    rows: list[list[Cell]] = [
        [_TABLE4_NAMES[k], Pair(_f(stages.get(k), "{:.4f}"), _f(PAPER_TABLE4[k], "{:.4f}"))]
        for k in PAPER_TABLE4
    ]
    total = sum(v for v in stages.values() if math.isfinite(v))
    rows.append(["Total", Pair(f"{total:.4f}", f"{sum(PAPER_TABLE4.values()):.4f}")])
    note = (
        "PointCloud2 -> array is the detector node's conversion (a zero-copy view on the "
        "message buffer when the fields are packed float32)."
        if ros
        else "No PointCloud2 conversion ran (in-process core, no ROS 2)."
    )
    return [
        Paragraph(
            "Mean seconds per scan of each stage during the scenario, on this machine's CPU "
            "(the paper: its own GPU machine). Each cell: **ours** (paper's). " + note
        ),
        Table(["Stage", "Time (s)"], rows, emphasis=(len(rows) - 1,)),
    ]


def _card_value(v: Any) -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        return f"{v:.4g}"
    return f"{v:,}" if isinstance(v, int) and not isinstance(v, bool) else str(v)


def build_report(result: Any, card: dict[str, Any], versions: dict[str, str]) -> Report:
    """The demo's page from a :class:`coopmap.demo.DemoResult`, its model card and the
    library versions."""
    m = result.scenario.metrics
    ev = result.evaluation
    cfg = result.config
    lead = (
        f"The whole coopmap system on scenario `{m['scenario']}`: simulated XT-32 scans of "
        f"{len(m['robots'])} robots -> BEV -> CNN -> "
        + ("the ROS 2 nodes' message path" if result.ros else "the core in-process")
        + " -> fused semantic map and instance table -> scored against the ground truth; "
        f"and the paper's Tables 1, 3 and 4 with our figures beside the paper's. Everything "
        f"on this page ran in this demo, in {result.wall_s:.0f} s on {versions.get('machine', 'a CPU')}."
    )
    report = Report("coopmap demo report", lead)
    glance = Section(
        "At a glance",
        [
            KeyFigures(summary_figures(result)),
            Paragraph(
                "The map builder's three output modes on top of the static map of the hall "
                "(20 x 20 m, 10/152 m cells; map x to the right, y up) at the last tick, beside "
                "the ground-truth semantic map; numbers are instance ids. The GIF shows the "
                "instance map through the run."
            ),
            Figures(
                [
                    Figure("map_instance.png", "instance mode (ids on the instances)", 310),
                    Figure("map_semantic.png", "semantic mode (class colours)", 310, True),
                    Figure("map_occupancy.png", "occupancy (the OccupancyGrid of /map)", 310, True),
                    Figure("map_semantic_gt.png", "ground truth, semantic", 310, True),
                ]
            ),
            Figures(
                [
                    Figure(f, caption, 310 if f == "run.gif" else None)
                    for f, caption in (
                        ("run.gif", "the run: the fused instance map, ids on the instances"),
                        ("errors.png", "localisation errors over the run (the paper's Figure 5)"),
                    )
                    if f in result.files
                ]
            ),
        ],
    )
    report.sections.append(glance)

    ran: list[list[Cell]] = [
        [
            "scenario",
            f"{m['scenario']}, {m['duration_s']:g} s, {m['ticks']} ticks, seed {m['seed']}",
        ],
        ["robots", ", ".join(m["robots"])],
        ["detection source", "cnn (the network on every simulated scan)"],
        [
            "message path",
            "ROS 2 encodings in-process (PointCloud2, PoseArray, Image, CDR into the MCAP bag)"
            if result.ros
            else "in-process core (no ROS 2)",
        ],
        ["Table 1 test split", f"{ev.n_samples} scans, seed {cfg.test_seed}"],
        ["backend", f"{cfg.backend}, {cfg.threads} threads, score > {cfg.score_threshold:g}"],
    ]
    model_rows: list[list[Cell]] = [[k.replace("_", " "), _card_value(v)] for k, v in card.items()]
    step_rows: list[list[Cell]] = [[k, f"{v:.1f}"] for k, v in result.steps.items()]
    step_rows.append(["total", f"{result.wall_s:.1f}"])
    what_blocks: list[Block] = [
        Row(
            [
                Table(["run", ""], ran),
                Table(["model card", ""], model_rows),
                Table(["library", "version"], [[k, v] for k, v in versions.items()]),
                Table(["demo step", "wall time (s)"], step_rows, emphasis=(len(step_rows) - 1,)),
            ]
        )
    ]
    what_blocks += [Paragraph(f"**Note:** {n}") for n in result.notes]
    what = Section("What ran", what_blocks)
    report.sections.append(what)
    t3 = _table3(m)
    if result.scenario.builder is not None:
        t3 += _instance_table(result.scenario.builder.table())
    report.sections.append(Section("Table 3: merged map and localisation", t3))
    frames = [
        Figure(p.name, f"{p.stem.removeprefix('frame_')}: BEV (intensity, height, density) with "
               "predicted boxes (class colours) and visible ground truth (white); predicted "
               "segmentation", 635)
        for k, p in sorted(result.files.items())
        if k.startswith("frame_")
    ]  # fmt: skip
    report.sections.append(
        Section(
            "Per-robot detector frames",
            [
                Paragraph(
                    "What each robot's detector saw and answered at one tick, in the robot's "
                    "view: forward is up, its left is left, 10 x 10 m."
                ),
                Figures(frames),
            ],
        )
    )
    report.sections.append(Section("Table 1: synthetic test set", _table1(ev)))
    report.sections.append(
        Section("Table 4: per-stage timings", _table4(result.stages, result.ros))
    )
    real = result.real
    counts = ", ".join(f"{k} {v}" for k, v in sorted(real.get("per_class", {}).items())) or "none"
    report.sections.append(
        Section(
            "A real scan: Hesai XT-32 in an office",
            [
                Paragraph(
                    f"`{Path(real.get('file', '')).name}` ({real.get('points', 0)} points), "
                    "ground-relative (the lowest point is the floor, as the paper's detection "
                    f"node does), {real.get('detections', 0)} detections: {counts}; "
                    f"{real.get('ms', 0.0):.0f} ms. The network never saw real data."
                ),
                Figures(
                    [Figure("real_xt32.png", "real XT-32 scan: BEV + boxes, segmentation", 660)]
                ),
            ],
        )
    )
    limits = [
        f"The network is the `{card.get('preset', '-')}` preset ({card.get('backbone', '-')}, "
        f"input {card.get('grid', '-')}), trained on a CPU, not the paper's ResNet-50 at "
        "608 x 608 trained on a GPU; Table 1 uses "
        f"{ev.n_samples} test scans, the paper's test set 1,965.",
        "Table 3 of the paper covers its scenarios 1 and 2 together; this run is one "
        f"scenario of {m['duration_s']:g} s, so only its classes have rows.",
        (
            "The ROS 2 part runs the nodes' message conversions and CDR serialization in "
            "this process, deterministically; it starts no DDS graph (`coopmap ros launch` "
            "does, with one process per node)."
            if result.ros
            else "ROS 2 did not run: the core ran in-process without the message path."
        ),
        "Table 4: our CPU against the paper's GPU machine; the paper's PointCloud2 "
        "conversion was a Python loop, ours is a NumPy view.",
    ]
    report.sections.append(Section("Limits of this run", [Bullets(limits)]))
    files = [
        ["report.md, report.html", "this report"],
        ["map_instance.png, map_semantic.png, map_occupancy.png", "the three map modes"],
        ["instances.csv", "the final instance table"],
        ["scenario/", "metrics.json, tracks.csv (instance table per tick), errors.csv, static map"],
        ["evaluation/", "metrics.json and report.md of Table 1"],
    ]
    if result.ros:
        files.append(
            [
                f"{result.files.get('demo_bag', Path('demo_bag')).name}/",
                "rosbag2 MCAP of every topic: /<robot>/points, pose, detections, segmentation, "
                "markers, /tf, /map, /map_semantic, /map_instance, /tracks; open the .mcap in "
                "Foxglove Studio or `ros2 bag play`",
            ]
        )
    report.sections.append(
        Section(
            "Files",
            [
                Table(["file", "content"], files),  # type: ignore[arg-type]
                Paragraph(
                    "Reproduce: `make demo` (or `coopmap demo --out demo_out`; `--duration`, "
                    "`--samples`, `--weights`, `--no-ros`). Open the bag in Foxglove Studio "
                    "(Open local file -> the .mcap; 3D panel in frame `map`) or replay it with "
                    "`ros2 bag play`."
                ),
            ],
        )
    )
    return report


def summary_figures(result: Any) -> list[tuple[str, str, str]]:
    """(figure, ours, paper's or "-") of the headline cards and the CLI's summary table."""
    m, ev = result.scenario.metrics, result.evaluation
    trk = m.get("tracking") or {}
    loc = m["localization"]
    seg = ev.segmentation

    def pct(v: float) -> str:
        return _f(v, "{:.1f} %", 100)

    return [
        ("mAP@0.5, test set (Table 1)", pct(ev.detection.map("paper")), "94.7 %"),
        ("segmentation mIoU (Table 1)", pct(seg.miou_without_background), "68.8 %"),
        ("merged-map IoU (Table 3)", pct(m["map"]["mean_iou"]), "70.2 %"),
        ("x / y error, m (Table 3)", f"{loc['x_err']:.3f} / {loc['y_err']:.3f}", "0.030 / 0.027"),
        ("yaw error, rad (Table 3)", f"{loc['yaw_err']:.3f}", "0.135"),
        ("ID switches (tracking)", str(trk.get("id_switches", "-")), "-"),
        ("MOTA / IDF1 (tracking)", f"{_f(trk.get('mota'), '{:.2f}')} / {_f(trk.get('idf1'), '{:.2f}')}", "-"),
        ("prediction per scan, s (Table 4)", f"{result.stages['prediction']:.3f}", "0.041"),
        ("demo wall time, s", f"{result.wall_s:.0f}", "-"),
    ]  # fmt: skip
