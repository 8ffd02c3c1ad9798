"""The report of one scenario run (``coopmap map``): Table 3 and what goes with it."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from coopmap.report.document import Block, Figure, Figures, Paragraph, Report, Section
from coopmap.report.results import ScenarioMetrics
from coopmap.report.tables import (
    class_label,
    goals_table,
    table3,
    timings_table,
    tracking_table,
)

__all__ = ["MAP_FIGURES", "MAP_WIDTH", "scenario_report", "table3_intro", "write_scenario_report"]

MAP_WIDTH = 640
"""Display width (CSS px) of each map picture: two side by side on the page, text at
about 0.75 of its pixel size."""

MAP_FIGURES: tuple[tuple[str, str], ...] = (
    ("map_instance.png", "instance mode: instance colours, ids beside the instances"),
    ("map_semantic.png", "semantic mode: class colours"),
    ("map_semantic_gt.png", "ground truth, semantic"),
    ("map_occupancy.png", "occupancy: the OccupancyGrid of /map"),
)
"""The map pictures of a run folder and their captions."""


def table3_intro(m: ScenarioMetrics) -> Paragraph:
    """The paragraph above Table 3: what was scored and how."""
    return Paragraph(
        f"Scenario `{m.scenario}`: {m.duration_s:g} s simulated ({m.ticks} ticks at 10 Hz), "
        f"robots {', '.join(m.robots)}, detections from `{m.source}`. The fused map is scored "
        "per pixel against the ground-truth map (full footprints) on "
        f"{m.map.snapshots} snapshots; localisation errors are mean absolute errors of the "
        "matched instances (yaw of symmetric classes modulo pi). Each cell: **ours** "
        "(paper's); the paper's figures are its CNN over its scenarios 1 and 2 together, this "
        "run has rows only for the classes of its scenario."
    )


def _velocity(m: ScenarioMetrics) -> list[Block]:
    if not m.velocity:
        return []
    per = ", ".join(f"{class_label(k)} {v:.3f}" for k, v in m.velocity.items())
    return [
        Paragraph(
            "Velocities (beyond the paper: the instances' Kalman filters): mean |v - v_gt| of "
            f"the instance nearest to each object, m/s: {per}; all {m.speed_err:.3f}."
        )
    ]


def _other_robots(m: ScenarioMetrics) -> list[Block]:
    o = m.other_robots
    if not o:
        return []
    return [
        Paragraph(
            "Robots of another fleet (of the detection robots' class, RB-Kairos, so not in "
            f"Table 3; beyond the paper): x / y error {o['x_err']:.4f} / {o['y_err']:.4f} m, "
            f"yaw error {o['yaw_err']:.3f} rad over {int(o['matched'])} matches "
            f"({int(o['missed'])} missed)."
        )
    ]


def scenario_report(metrics: ScenarioMetrics | Mapping[str, Any], figures: bool = True) -> Report:
    """The document of a run: maps (file names of a run folder), Table 3, tracking,
    velocities, goals and timings.

    Args:
        metrics: the run's scores (typed, or the ``metrics.json`` dict).
        figures: reference the run folder's map pictures and ``errors.png``.
    """
    m = metrics if isinstance(metrics, ScenarioMetrics) else ScenarioMetrics.from_dict(metrics)
    report = Report(
        f"coopmap map: scenario `{m.scenario}`, detector `{m.source}`",
        f"{m.duration_s:g} s simulated ({m.ticks} ticks), seed {m.seed}, robots "
        f"{', '.join(m.robots)}, {m.robot_poses}; map scored on {m.map.snapshots} snapshots.",
    )
    if figures:
        maps = [Figure(f, caption, MAP_WIDTH) for f, caption in MAP_FIGURES]
        report.sections.append(
            Section(
                "Maps at the last tick",
                [
                    Figures(maps),
                    Figures([Figure("errors.png", "localisation errors over the run", 860)]),
                ],
            )
        )
    t3: list[Block] = [
        table3_intro(m),
        *table3(m),
        *tracking_table(m),
        *_velocity(m),
        *_other_robots(m),
    ]
    report.sections.append(Section("Table 3: merged map semantic evaluation and localisation", t3))
    goals = goals_table(m)
    if goals:
        report.sections.append(Section("Goals", goals))
    tim = timings_table(m)
    if tim:
        report.sections.append(Section("Timings", tim))
    return report


def write_scenario_report(metrics: Mapping[str, Any], figures: bool = True) -> str:
    """``report.md`` of a run from its ``metrics.json`` dict (see :func:`scenario_report`)."""
    return scenario_report(metrics, figures).to_markdown()
