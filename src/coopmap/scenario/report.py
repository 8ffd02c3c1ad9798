"""The paper's Table 3 layout for a run, with the paper's figures beside ours.

Table 3 of the paper ("Merged Map Semantic Evaluation: Per-pixel Precision, Recall, and
IoU; Localization Evaluation: X, Y, Yaw errors") covers both simulated scenarios
together; a single run fills the rows of the classes it contains. RB-Kairos, the
detection robots' class, is left out as the paper did.
"""

from __future__ import annotations

from typing import Any

from coopmap.classes import CLASSES

__all__ = ["PAPER_TABLE3", "PAPER_TABLE3_TOTAL", "merge_metrics", "summary_table", "write_report"]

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
    vel = metrics.get("velocity") or {}
    if vel.get("per_class"):
        lines += [
            "## Velocities (beyond the paper: the instances' Kalman filters)",
            "",
            "Mean |v - v_gt| of the instance nearest to each object, m/s: "
            + ", ".join(f"{k} {v:.3f}" for k, v in vel["per_class"].items())
            + f"; all {vel['speed_err']:.3f}.",
            "",
        ]
    goals = metrics.get("goals") or {}
    if goals:
        note = "" if metrics["source"] == "oracle" else " (they are set for oracle detections)"
        lines += [
            f"## Goals of issue 6 at the default oracle noise{note}",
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
            "| step | mean (ms) | median (ms) | p95 (ms) | max (ms) |",
            "|---|---|---|---|---|",
        ]
        for k, v in tim.items():
            if isinstance(v, dict):
                lines.append(
                    f"| {k} | {v['mean_ms']:.2f} | {v['median_ms']:.2f} | {v['p95_ms']:.2f} | "
                    f"{v['max_ms']:.2f} |"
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
            f"id switches {trk['id_switches']}, MOTA {trk['mota']:.3f}, IDF1 {trk['idf1']:.3f}"
        )
        step = (metrics.get("timings") or {}).get("builder_step")
        if step:
            table.caption += f"; builder step {step['mean_ms']:.2f} ms"
    return table


def _weighted(rows: list[dict[str, Any]], keys: tuple[str, ...]) -> dict[str, Any]:
    """Sample-weighted mean of ``keys`` over per-class rows with a ``samples`` count."""
    n = sum(r["samples"] for r in rows)
    out: dict[str, Any] = {k: sum(r[k] * r["samples"] for r in rows) / n for k in keys}
    out["samples"] = n
    return out


def merge_metrics(runs: list[dict[str, Any]]) -> dict[str, Any]:
    """One Table 3 over several runs (the paper's covers its scenarios 1 and 2 together).

    Per class, scores of a class seen in several runs are averaged weighted by their
    samples; the map means are over the merged classes, the localisation totals pooled
    over all matched samples; tracking counts are summed and its rates averaged.
    """
    from coopmap.scenario.run import check_goals

    seg_keys, loc_keys = ("precision", "recall", "iou"), ("x_err", "y_err", "yaw_err")
    seg: dict[str, list[dict[str, Any]]] = {}
    loc: dict[str, list[dict[str, Any]]] = {}
    for m in runs:
        for name, row in m["map"]["per_class"].items():
            seg.setdefault(name, []).append(row)
        for name, row in m["localization"]["per_class"].items():
            loc.setdefault(name, []).append(row)
    order = [c.name for c in CLASSES]
    per_seg = {k: _weighted(seg[k], seg_keys) for k in order if k in seg}
    per_loc = {k: _weighted(loc[k], loc_keys) for k in order if k in loc}
    mean = {
        f"mean_{k}": sum(r[k] for r in per_seg.values()) / max(len(per_seg), 1) for k in seg_keys
    }
    pooled = (
        _weighted(list(per_loc.values()), loc_keys) if per_loc else dict.fromkeys(loc_keys, 0.0)
    )
    trk = [m["tracking"] for m in runs if m.get("tracking")]
    tracking: dict[str, Any] = {}
    if trk:
        for k in ("id_switches", "fragmentations", "matches", "misses", "false_positives"):
            tracking[k] = sum(int(t[k]) for t in trk)
        for k in ("mota", "motp", "idf1", "precision", "recall"):
            tracking[k] = sum(float(t[k]) for t in trk) / len(trk)
    merged: dict[str, Any] = {
        "scenario": "+".join(m["scenario"] for m in runs),
        "source": "+".join(sorted({m["source"] for m in runs})),
        "seed": runs[0]["seed"],
        "duration_s": sum(m["duration_s"] for m in runs),
        "ticks": sum(m["ticks"] for m in runs),
        "robots": sorted({r for m in runs for r in m["robots"]}),
        "map": {
            "per_class": per_seg,
            **mean,
            "snapshots": sum(m["map"]["snapshots"] for m in runs),
        },
        "localization": {**{k: pooled[k] for k in loc_keys}, "per_class": per_loc},
        "tracking": tracking,
        "runs": {m["scenario"]: m["goals"] for m in runs},
    }
    merged["goals"] = check_goals(merged)
    return merged
