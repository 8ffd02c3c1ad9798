"""Typed result objects for the reports: a scenario run's scores as dataclasses.

:func:`coopmap.scenario.run_scenario` keeps its scores as ``metrics.json`` holds them (a
nested dict); :meth:`ScenarioMetrics.from_dict` reads that dict (or a parsed
``metrics.json``) into the typed objects the table builders use. Percent-free: map
scores are fractions in [0, 1], errors metres and radians, times milliseconds.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, fields
from typing import Any, TypeVar

from coopmap.classes import CLASS_NAMES, CLASSES

__all__ = [
    "ClassLocalization",
    "ClassMapScore",
    "Goal",
    "Localization",
    "MapScores",
    "ScenarioMetrics",
    "StepTiming",
    "Tracking",
]


R = TypeVar("R")


def _f(d: Mapping[str, Any], key: str, default: float = 0.0) -> float:
    v = d.get(key)
    return default if v is None else float(v)


_READERS: dict[str, Callable[[Mapping[str, Any], str], Any]] = {
    "float": _f,
    "int": lambda d, k: int(d.get(k, 0)),
    "bool": lambda d, k: bool(d.get(k)),
}
"""How :func:`_from_fields` reads a field of each scalar type (missing: 0 / False)."""


def _from_fields(cls: type[R], d: Mapping[str, Any], **given: Any) -> R:
    """An instance of the dataclass ``cls`` whose scalar fields are read from ``d`` by
    name (float, int, bool; missing or None: 0); the other fields come in ``given``."""
    values = {f.name: _READERS[str(f.type)](d, f.name) for f in fields(cls) if f.name not in given}  # type: ignore[arg-type]
    return cls(**values, **given)


@dataclass(frozen=True)
class ClassMapScore:
    """Per-pixel scores of one class in the fused map, averaged over ``samples`` snapshots."""

    precision: float
    recall: float
    iou: float
    samples: int


@dataclass(frozen=True)
class MapScores:
    """The fused semantic map against the ground-truth map (Table 3, left half)."""

    per_class: dict[str, ClassMapScore]
    mean_precision: float
    mean_recall: float
    mean_iou: float
    snapshots: int

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> MapScores:
        per = {k: _from_fields(ClassMapScore, v) for k, v in (d.get("per_class") or {}).items()}
        return _from_fields(cls, d, per_class=per)


@dataclass(frozen=True)
class ClassLocalization:
    """Mean absolute errors of one class's matched instances over ``samples`` matches."""

    x_err: float
    y_err: float
    yaw_err: float
    samples: int


@dataclass(frozen=True)
class Localization:
    """Localisation errors pooled over all matched samples (Table 3, right half)."""

    x_err: float
    y_err: float
    yaw_err: float
    per_class: dict[str, ClassLocalization]
    matched: int

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> Localization:
        per = {k: _from_fields(ClassLocalization, v) for k, v in (d.get("per_class") or {}).items()}
        matched = int(d.get("matched", sum(v.samples for v in per.values())))
        return _from_fields(cls, d, per_class=per, matched=matched)


@dataclass(frozen=True)
class Tracking:
    """CLEAR-MOT and identity scores (motmetrics); MOTP in metres."""

    id_switches: int
    mota: float
    idf1: float
    motp: float
    precision: float
    recall: float
    fragmentations: int

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> Tracking | None:
        return _from_fields(cls, d) if d else None


@dataclass(frozen=True)
class Goal:
    """One goal of the run: its measured value and whether it is met."""

    value: float
    met: bool


@dataclass(frozen=True)
class StepTiming:
    """Milliseconds of one step of the run loop."""

    mean_ms: float
    median_ms: float
    p95_ms: float
    max_ms: float
    count: int


def _pose_error(p: Any) -> dict[str, Any] | None:
    """The pose-error spec of a run when it was on (a merged run's list: the first on)."""
    specs = p if isinstance(p, list) else [p]
    on = [dict(q) for q in specs if isinstance(q, Mapping) and q.get("enabled")]
    return on[0] if on else None


@dataclass
class ScenarioMetrics:
    """A scenario run's scores (``metrics.json`` of ``coopmap map``), typed.

    Attributes:
        scenario, source, seed, duration_s (s), ticks, robots: what ran.
        classes: the class names of the scenario's scored objects (no detection robots),
            in class-id order; None when the metrics predate the field.
        map, localization, tracking: Table 3 and the MOT scores (None: not scored).
        velocity: mean |v - v_gt| per class name, m/s; speed_err: over all classes.
        other_robots: ``x_err`` / ``y_err`` (m), ``yaw_err`` (rad), ``matched``,
            ``missed`` of the robots of the detection robots' class that are not of the
            fleet (another fleet's; not in Table 3); None when the scenario has none.
        goals: goal text -> :class:`Goal`.
        timings: step -> :class:`StepTiming`; wall_s: the run's wall time, s.
        pose_error: the robots' localisation error model (``PoseErrorSpec`` fields) when
            it was on, else None (the robots reported their exact poses).
    """

    scenario: str
    source: str
    seed: int
    duration_s: float
    ticks: int
    robots: list[str]
    classes: list[str] | None
    map: MapScores
    localization: Localization
    tracking: Tracking | None = None
    velocity: dict[str, float] = field(default_factory=dict)
    speed_err: float = 0.0
    goals: dict[str, Goal] = field(default_factory=dict)
    timings: dict[str, StepTiming] = field(default_factory=dict)
    wall_s: float = 0.0
    pose_error: dict[str, Any] | None = None
    other_robots: dict[str, float] | None = None

    @property
    def robot_poses(self) -> str:
        """How the robots' poses were reported, in words."""
        p = self.pose_error
        if not p:
            return "exact robot poses"
        return (
            f"robot poses with AMCL-like error (noise {100 * p.get('sigma_xy', 0):g} cm, "
            f"{p.get('sigma_yaw_deg', 0):g} deg; drift {100 * p.get('drift_xy', 0):g} cm, "
            f"{p.get('drift_yaw_deg', 0):g} deg)"
        )

    @classmethod
    def from_dict(cls, m: Mapping[str, Any]) -> ScenarioMetrics:
        """Read the dict of :func:`~coopmap.scenario.run_scenario` or ``metrics.json``."""
        vel = m.get("velocity") or {}
        tim = m.get("timings") or {}
        classes = m.get("classes")
        return cls(
            scenario=str(m["scenario"]),
            source=str(m.get("source", "-")),
            seed=int(m.get("seed", 0)),
            duration_s=float(m.get("duration_s", 0.0)),
            ticks=int(m.get("ticks", 0)),
            robots=[str(r) for r in m.get("robots", [])],
            classes=None if classes is None else [str(c) for c in classes],
            map=MapScores.from_dict(m["map"]),
            localization=Localization.from_dict(m["localization"]),
            tracking=Tracking.from_dict(m.get("tracking") or {}),
            velocity={str(k): float(v) for k, v in (vel.get("per_class") or {}).items()},
            speed_err=_f(vel, "speed_err"),
            other_robots=None
            if not m.get("localization_other_robots")
            else {str(k): float(v) for k, v in m["localization_other_robots"].items()},
            goals={str(k): _from_fields(Goal, g) for k, g in (m.get("goals") or {}).items()},
            timings={
                str(k): _from_fields(StepTiming, v)
                for k, v in tim.items()
                if isinstance(v, Mapping)
            },
            wall_s=_f(tim, "wall_s"),
            pose_error=_pose_error(m.get("pose_error")),
        )

    def present_classes(self) -> list[str]:
        """The scored classes of the scenario, in class-id order.

        ``classes`` when known; otherwise the classes with a matched instance or some
        recall in the map (an older ``metrics.json``).
        """
        if self.classes is not None:
            keep = set(self.classes)
        else:
            keep = set(self.localization.per_class)
            keep |= {k for k, v in self.map.per_class.items() if v.recall > 0}
        return [c.name for c in CLASSES if c.name in keep]

    def false_positive_classes(self) -> list[str]:
        """Classes not in the scenario that the fused map painted (false positives only)."""
        present = set(self.present_classes())
        return [n for n in CLASS_NAMES if n in self.map.per_class and n not in present]
