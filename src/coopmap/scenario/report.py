"""Table 3 of a scenario run (or merged over runs), for ``coopmap map``.

Table 3 of the paper ("Merged Map Semantic Evaluation: Per-pixel Precision, Recall, and
IoU; Localization Evaluation: X, Y, Yaw errors") covers both simulated scenarios
together; a single run fills the rows of the classes it contains. RB-Kairos, the
detection robots' class, is left out as the paper did. The document and its tables are
built by :mod:`coopmap.report`; :func:`merge_metrics` pools several runs into one Table 3.
"""

from __future__ import annotations

from typing import Any

from coopmap.classes import CLASSES
from coopmap.report.reference import PAPER_TABLE3, PAPER_TABLE3_TOTAL
from coopmap.report.results import ScenarioMetrics
from coopmap.report.scenario import write_scenario_report
from coopmap.report.tables import T3_HEADER, table3_rows

__all__ = ["PAPER_TABLE3", "PAPER_TABLE3_TOTAL", "merge_metrics", "summary_table", "write_report"]


def write_report(metrics: dict[str, Any], figures: bool = True) -> str:
    """``report.md`` of a run: its maps, Table 3 (ours (paper's) per cell, rows only for
    the scenario's classes), tracking, velocities, goals and timings."""
    return write_scenario_report(metrics, figures)


def summary_table(metrics: dict[str, Any]) -> Any:
    """A rich Table of the run: Table 3's rows of the scenario's classes and the totals."""
    from rich import box
    from rich.table import Table

    m = ScenarioMetrics.from_dict(metrics)
    table = Table(
        title=f"{m.scenario} [{m.source}]: ours (paper's)", box=box.SIMPLE_HEAD, pad_edge=False
    )
    table.add_column("Class", no_wrap=True)
    for c in T3_HEADER[1:]:
        table.add_column(c.replace(" error", "").replace("Precision", "Prec."), justify="right")
    for label, cells, n in table3_rows(m):
        table.add_row(
            label,
            *(f"{c.ours}\n[dim]({c.paper})[/]" for c in cells),
            n,
            style="bold" if label == "Total" else None,
        )
    if m.tracking is not None:
        t = m.tracking
        table.caption = f"id switches {t.id_switches}, MOTA {t.mota:.3f}, IDF1 {t.idf1:.3f}"
        step = m.timings.get("builder_step")
        if step:
            table.caption += f"; builder step {step.mean_ms:.2f} ms"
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
    over all matched samples (another fleet's robots apart, pooled the same way);
    tracking counts are summed and its rates averaged.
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
        "classes": _merged_classes(runs),
        "pose_error": [m.get("pose_error") for m in runs],
        "map": {
            "per_class": per_seg,
            **mean,
            "snapshots": sum(m["map"]["snapshots"] for m in runs),
        },
        "localization": {**{k: pooled[k] for k in loc_keys}, "per_class": per_loc},
        "localization_other_robots": _merged_other_robots(runs),
        "tracking": tracking,
        "runs": {m["scenario"]: m["goals"] for m in runs},
    }
    merged["goals"] = check_goals(merged)
    return merged


def _merged_other_robots(runs: list[dict[str, Any]]) -> dict[str, Any] | None:
    """Another fleet's robots over the runs that have them: errors pooled over the matches,
    matches and misses summed (None when no run has any)."""
    rows = [o for m in runs if (o := m.get("localization_other_robots"))]
    if not rows:
        return None
    n = sum(int(o["matched"]) for o in rows)
    out: dict[str, Any] = {
        k: sum(float(o[k]) * int(o["matched"]) for o in rows) / n if n else 0.0
        for k in ("x_err", "y_err", "yaw_err")
    }
    out["matched"], out["missed"] = n, sum(int(o["missed"]) for o in rows)
    return out


def _merged_classes(runs: list[dict[str, Any]]) -> list[str] | None:
    """The union of the runs' scenario classes in class-id order (None if one lacks them)."""
    if any(m.get("classes") is None for m in runs):
        return None
    names = {n for m in runs for n in m["classes"]}
    return [c.name for c in CLASSES if c.name in names]
