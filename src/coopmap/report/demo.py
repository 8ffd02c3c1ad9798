"""The demo's one-page report: every table and picture of one ``coopmap demo`` run.

:func:`build_report` takes the :class:`coopmap.demo.DemoResult`, the model card and the
library versions and returns the :class:`~coopmap.report.document.Report` the demo
writes as ``report.md`` and ``report.html``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from coopmap.report.document import (
    Block,
    Bullets,
    Cell,
    Figure,
    Figures,
    KeyFigures,
    Paragraph,
    Report,
    Row,
    Section,
    Table,
)
from coopmap.report.evaluation import table1_intro
from coopmap.report.reference import PAPER_HEADLINE
from coopmap.report.results import ScenarioMetrics
from coopmap.report.scenario import MAP_FIGURES, MAP_WIDTH, table3_intro
from coopmap.report.tables import (
    fmt,
    instance_table,
    table1,
    table1_maps,
    table3,
    table4,
    tracking_table,
)

__all__ = ["build_report", "summary_figures"]


def _card_value(v: Any) -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        return f"{v:.4g}"
    return f"{v:,}" if isinstance(v, int) and not isinstance(v, bool) else str(v)


def _glance(result: Any, m: ScenarioMetrics) -> Section:
    maps = [Figure(f, caption, MAP_WIDTH) for f, caption in MAP_FIGURES if f in result.files]
    more = [
        Figure(f, caption, MAP_WIDTH if f == "run.gif" else 860)
        for f, caption in (
            ("errors.png", "localisation errors over the run (the paper's Figure 5)"),
            ("run.gif", "the run: the fused instance map, ids beside the instances"),
        )
        if f in result.files
    ]
    return Section(
        "At a glance",
        [
            KeyFigures(summary_figures(result)),
            Paragraph(
                "The map builder's output modes on the static map of the hall at the last "
                "tick, beside the ground-truth semantic map: axes in metres of the map "
                "frame (x to the right, y up), a scale bar and the legend of the classes "
                f"in the scenario (`{m.scenario}`). Numbers are instance ids; the robots "
                "carry their names."
            ),
            Figures(maps),
            Figures(more),
        ],
    )


def _what_ran(
    result: Any, m: ScenarioMetrics, card: dict[str, Any], versions: dict[str, str]
) -> Section:
    ev, cfg = result.evaluation, result.config
    ran: list[list[Cell]] = [
        ["scenario", f"{m.scenario}, {m.duration_s:g} s, {m.ticks} ticks, seed {m.seed}"],
        ["robots", ", ".join(m.robots)],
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
    blocks: list[Block] = [
        Row(
            [
                Table(["run", ""], ran),
                Table(["model card", ""], model_rows),
                Table(["library", "version"], [[k, v] for k, v in versions.items()]),
                Table(["demo step", "wall time (s)"], step_rows, emphasis=(len(step_rows) - 1,)),
            ]
        )
    ]
    blocks += [Paragraph(f"**Note:** {n}") for n in result.notes]
    return Section("What ran", blocks)


def _frames(result: Any) -> Section:
    frames = [
        Figure(
            p.name,
            f"{p.stem.removeprefix('frame_')}: BEV (intensity, height, density) "
            "with predicted boxes (class colours) and visible ground truth (white); "
            "predicted segmentation",
        )
        for k, p in sorted(result.files.items())
        if k.startswith("frame_")
    ]
    return Section(
        "Per-robot detector frames",
        [
            Paragraph(
                "What each robot's detector saw and answered at one tick, in the robot's "
                "view: forward is up, its left is left, 10 x 10 m per panel (the robot at the "
                "bottom centre); white: the visible ground truth."
            ),
            Figures(frames),
        ],
    )


def _real(result: Any) -> Section:
    real = result.real
    counts = ", ".join(f"{k} {v}" for k, v in sorted(real.get("per_class", {}).items())) or "none"
    return Section(
        "A real scan: Hesai XT-32 in an office",
        [
            Paragraph(
                f"`{Path(real.get('file', '')).name}` ({real.get('points', 0)} points), "
                "ground-relative (the lowest point is the floor, as the paper's detection "
                f"node does), {real.get('detections', 0)} detections: {counts}; "
                f"{real.get('ms', 0.0):.0f} ms. The network never saw real data."
            ),
            Figures([Figure("real_xt32.png", "real XT-32 scan: BEV + boxes, segmentation")]),
        ],
    )


def _limits(result: Any, m: ScenarioMetrics, card: dict[str, Any]) -> Section:
    ev = result.evaluation
    return Section(
        "Limits of this run",
        [
            Bullets(
                [
                    f"The network is the `{card.get('preset', '-')}` preset "
                    f"({card.get('backbone', '-')}, input {card.get('grid', '-')}), trained "
                    "on a CPU, not the paper's ResNet-50 at 608 x 608 trained on a GPU; "
                    f"Table 1 uses {ev.n_samples} test scans, the paper's test set 1,965.",
                    "Table 3 of the paper covers its scenarios 1 and 2 together; this run is "
                    f"one scenario of {m.duration_s:g} s, so only its classes have rows.",
                    (
                        "The ROS 2 part runs the nodes' message conversions and CDR "
                        "serialization in this process, deterministically; it starts no DDS "
                        "graph (`coopmap ros launch` does, with one process per node)."
                        if result.ros
                        else "ROS 2 did not run: the core ran in-process without the message path."
                    ),
                    "Table 4: our CPU against the paper's GPU machine; the paper's "
                    "PointCloud2 conversion was a Python loop, ours is a NumPy view.",
                ]
            )
        ],
    )


def _files(result: Any) -> Section:
    files: list[list[Cell]] = [
        ["report.md, report.html", "this report"],
        ["map_instance.png, map_semantic.png, map_occupancy.png", "the three map modes"],
        ["instances.csv", "the final instance table"],
        ["scenario/", "metrics.json, tracks.csv (instance table per tick), errors.csv, static map"],
        ["evaluation/", "metrics.json and report.md of Table 1"],
    ]
    if result.ros:
        bag = result.files.get("demo_bag", Path("demo_bag")).name
        files.append(
            [
                f"{bag}/",
                "rosbag2 MCAP of every topic: /<robot>/points (every 5th scan), pose, "
                "detections (PoseArray, the paper's encoding), markers (MarkerArray: boxes "
                "and class labels, the one to view), segmentation, /tf, /map, /map_semantic, "
                "/map_instance, /tracks",
            ]
        )
    return Section(
        "Files",
        [
            Table(["file", "content"], files),
            Paragraph(
                "Reproduce: `make demo` (or `coopmap demo --out demo_out`; `--duration`, "
                "`--samples`, `--weights`, `--no-ros`). Open the bag in Foxglove (Open local "
                "file -> the .mcap; 3D panel in frame `map`, topics /<robot>/markers and "
                "/tracks) or replay it with `ros2 bag play`."
            ),
        ],
    )


def build_report(result: Any, card: dict[str, Any], versions: dict[str, str]) -> Report:
    """The demo's page from a :class:`coopmap.demo.DemoResult`, its model card and the
    library versions."""
    m = ScenarioMetrics.from_dict(result.scenario.metrics)
    ev = result.evaluation
    lead = (
        f"The whole coopmap system on scenario `{m.scenario}`: simulated XT-32 scans of "
        f"{len(m.robots)} robots -> BEV -> CNN -> "
        + ("the ROS 2 nodes' message path" if result.ros else "the core in-process")
        + " -> fused semantic map and instance table -> scored against the ground truth; "
        "and the paper's Tables 1, 3 and 4 with our figures beside the paper's. Everything "
        f"on this page ran in this demo, in {result.wall_s:.0f} s on "
        f"{versions.get('machine', 'a CPU')}."
    )
    report = Report("coopmap demo report", lead)
    report.sections += [_glance(result, m), _what_ran(result, m, card, versions)]
    t3: list[Block] = [table3_intro(m), *table3(m), *tracking_table(m)]
    if result.scenario.builder is not None:
        t3 += instance_table(result.scenario.builder.table())
    report.sections.append(Section("Table 3: merged map and localisation", t3))
    report.sections.append(_frames(result))
    t1: list[Block] = [
        table1_intro(
            ev,
            "fresh synthetic test scans, generated in-process from test scenes "
            "the training never saw",
        ),
        *table1(ev),
        table1_maps(ev),
    ]
    report.sections.append(Section("Table 1: synthetic test set", t1))
    report.sections.append(Section("Table 4: per-stage timings", table4(result.stages, result.ros)))
    report.sections += [_real(result), _limits(result, m, card), _files(result)]
    return report


def summary_figures(result: Any) -> list[tuple[str, str, str]]:
    """(figure, ours, paper's or "-") of the headline cards and the CLI's summary table."""
    m, ev = ScenarioMetrics.from_dict(result.scenario.metrics), result.evaluation
    loc, trk, p = m.localization, m.tracking, PAPER_HEADLINE

    def pct(v: float | None) -> str:
        return fmt(v, "{:.1f} %", 100)

    mota = "-" if trk is None else f"{trk.mota:.2f} / {trk.idf1:.2f}"
    return [
        ("mAP@0.5, test set (Table 1)", pct(ev.detection.map("paper")), pct(p["map@0.5"])),
        (
            "segmentation mIoU (Table 1)",
            pct(ev.segmentation.miou_without_background),
            pct(p["miou"]),
        ),
        ("merged-map IoU (Table 3)", pct(m.map.mean_iou), pct(p["map_iou"])),
        (
            "x / y error, m (Table 3)",
            f"{loc.x_err:.3f} / {loc.y_err:.3f}",
            f"{p['x_err']:.3f} / {p['y_err']:.3f}",
        ),
        ("yaw error, rad (Table 3)", f"{loc.yaw_err:.3f}", f"{p['yaw_err']:.3f}"),
        ("ID switches (tracking)", "-" if trk is None else str(trk.id_switches), "-"),
        ("MOTA / IDF1 (tracking)", mota, "-"),
        (
            "prediction per scan, s (Table 4)",
            f"{result.stages['prediction']:.3f}",
            f"{p['prediction_s']:.3f}",
        ),
        ("demo wall time, s", f"{result.wall_s:.0f}", "-"),
    ]
