"""The paper's Table 3 layout for a run, with the paper's figures beside ours.

Table 3 of the paper ("Merged Map Semantic Evaluation: Per-pixel Precision, Recall, and
IoU; Localization Evaluation: X, Y, Yaw errors") covers both simulated scenarios
together; a single run fills the rows of the classes it contains. RB-Kairos, the
detection robots' class, is left out as the paper did.
"""

from __future__ import annotations

from typing import Any

from coopmap.classes import CLASSES

__all__ = ["PAPER_TABLE3", "PAPER_TABLE3_TOTAL", "summary_table", "write_report"]

PAPER_TABLE3: dict[str, tuple[float, float, float, float, float, float] | None] = {
    # class: (precision %, recall %, IoU %, x error m, y error m, yaw error rad)
    "person": (63.92, 67.86, 49.19, 0.0695, 0.0152, 0.08),
    "trash_bin": (71.84, 79.31, 62.63, 0.0082, 0.0139, 2.90),
    "chair": (85.84, 78.14, 69.52, 0.0149, 0.0072, 0.08),
    "pallet_box": (95.05, 88.21, 84.38, 0.0089, 0.0134, 0.02),
    "table": (87.20, 84.17, 74.82, 0.0246, 0.0316, 0.56),
    "trash_can": (94.38, 91.88, 87.32, 0.0169, 0.0135, 1.55),
    "cart": (91.97, 92.22, 85.51, 0.0101, 0.0254, 0.04),
    "pallet_jack": (81.56, 54.17, 48.32, 0.0707, 0.0332, 0.07),
    "youbot": (68.45, 60.52, 48.17, 0.0500, 0.0537, 0.05),
    "rbkairos": None,  # used as detection robot, not evaluated
    "p3dx": (89.97, 76.68, 71.48, 0.0214, 0.0894, 0.49),
    "robotino": (85.77, 78.27, 70.72, 0.0188, 0.0146, 0.18),
    "p3at": (87.95, 79.38, 71.96, 0.0122, 0.0211, 0.09),
    "lift": (91.06, 75.41, 70.55, 0.0237, 0.0333, 0.38),
}
"""The paper's Table 3 (its CNN, scenarios 1 and 2 merged), per class."""
PAPER_TABLE3_TOTAL: tuple[float, float, float, float, float, float] = (
    84.55, 78.71, 70.22, 0.0298, 0.0274, 0.135,
)  # fmt: skip
"""The paper's Total row (yaw total with symmetric classes modulo pi)."""

_COLS = ("Precision (%)", "Recall (%)", "IoU (%)", "X error (m)", "Y error (m)", "Yaw error (rad)")
_FMT = ("{:.2f}", "{:.2f}", "{:.2f}", "{:.4f}", "{:.4f}", "{:.3f}")


def _ours(metrics: dict[str, Any], name: str) -> list[float | None]:
    m = metrics["map"]["per_class"].get(name)
    loc = metrics["localization"]["per_class"].get(name)
    seg = [100 * m["precision"], 100 * m["recall"], 100 * m["iou"]] if m else [None] * 3
    err = [loc["x_err"], loc["y_err"], loc["yaw_err"]] if loc else [None] * 3
    return seg + err


def _cell(ours: float | None, paper: float | None, fmt: str) -> str:
    a = "-" if ours is None else fmt.format(ours)
    b = "-" if paper is None else fmt.format(paper)
    return f"{a} ({b})"


def _rows(metrics: dict[str, Any]) -> list[tuple[str, list[str]]]:
    rows = []
    for c in CLASSES:
        paper = PAPER_TABLE3[c.name]
        label = f"{c.id}: {c.display}" + (" *" if paper is None else "")
        ours = _ours(metrics, c.name)
        rows.append(
            (
                label,
                [
                    _cell(o, None if paper is None else paper[k], _FMT[k])
                    for k, o in enumerate(ours)
                ],
            )
        )
    m, loc = metrics["map"], metrics["localization"]
    total = [
        100 * m["mean_precision"],
        100 * m["mean_recall"],
        100 * m["mean_iou"],
        loc["x_err"],
        loc["y_err"],
        loc["yaw_err"],
    ]
    rows.append(("Total", [_cell(o, PAPER_TABLE3_TOTAL[k], _FMT[k]) for k, o in enumerate(total)]))
    return rows


def write_report(metrics: dict[str, Any]) -> str:
    """``report.md``: Table 3 of the paper for this run, ours (paper's) in each cell,
    then tracking, goals and timings."""
    lines = [
        f"# coopmap map: scenario `{metrics['scenario']}`, detector `{metrics['source']}`",
        "",
        f"{metrics['duration_s']:g} s simulated ({metrics['ticks']} ticks), seed {metrics['seed']}, "
        f"robots {', '.join(metrics['robots'])}; map scored on {metrics['map']['snapshots']} snapshots.",
        "",
        "## Table 3: merged map semantic evaluation and localisation errors",
        "",
        "Each cell: **ours (paper)**. The paper's figures are its CNN over its scenarios 1 and 2 "
        "together; `-` where this run has no such object. Per-pixel scores against the "
        "ground-truth map (full footprints), averaged over snapshots; localisation errors are "
        "mean absolute errors of the matched instances (symmetric classes' yaw modulo pi).",
        "",
        "| Class | " + " | ".join(_COLS) + " |",
        "|---" * (len(_COLS) + 1) + "|",
    ]
    for label, cells in _rows(metrics):
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    lines += ["", "\\* Used as detection robot, therefore not considered in evaluation.", ""]
    trk = metrics.get("tracking") or {}
    if trk:
        lines += [
            "## Tracking (motmetrics)",
            "",
            "| id switches | MOTA | IDF1 | MOTP (m) | precision | recall | fragmentations |",
            "|---|---|---|---|---|---|---|",
            f"| {trk['id_switches']} | {trk['mota']:.3f} | {trk['idf1']:.3f} | {trk['motp']:.3f} | "
            f"{trk['precision']:.3f} | {trk['recall']:.3f} | {trk['fragmentations']} |",
            "",
        ]
    goals = metrics.get("goals") or {}
    if goals:
        lines += [
            "## Goals (oracle detections at the default noise)",
            "",
            "| goal | value | met |",
            "|---|---|---|",
        ]
        for k, g in goals.items():
            lines.append(f"| {k} | {g['value']:.4g} | {'yes' if g['met'] else 'NO'} |")
        lines.append("")
    tim = metrics.get("timings") or {}
    if tim:
        lines += [
            "## Timings",
            "",
            "| step | mean (ms) | p95 (ms) | max (ms) |",
            "|---|---|---|---|",
        ]
        for k, v in tim.items():
            if isinstance(v, dict):
                lines.append(
                    f"| {k} | {v['mean_ms']:.2f} | {v['p95_ms']:.2f} | {v['max_ms']:.2f} |"
                )
        lines += ["", f"Wall time {tim.get('wall_s', 0.0):.1f} s.", ""]
    return "\n".join(lines)


def summary_table(metrics: dict[str, Any]) -> Any:
    """A rich Table of the run: Table 3's rows that this run fills, and the totals."""
    from rich.table import Table

    table = Table(title=f"{metrics['scenario']} [{metrics['source']}]: ours (paper)")
    table.add_column("Class")
    for c in _COLS:
        table.add_column(c, justify="right")
    for label, cells in _rows(metrics):
        if label == "Total" or not cells[0].startswith("-") or not cells[3].startswith("-"):
            table.add_row(label, *cells, style="bold" if label == "Total" else None)
    trk = metrics.get("tracking") or {}
    if trk:
        table.caption = (
            f"id switches {trk['id_switches']}, MOTA {trk['mota']:.3f}, IDF1 {trk['idf1']:.3f}; "
            f"builder step {metrics['timings']['builder_step']['mean_ms']:.2f} ms"
        )
    return table
