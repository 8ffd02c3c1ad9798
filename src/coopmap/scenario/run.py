"""Run a scenario through a detection source and the map builder, and score it.

:func:`run_scenario` is the loop the ``coopmap map`` command, the demo and the ROS
scenario player share. Per tick (10 Hz) it

1. simulates the world: ground truth and every detection robot's LiDAR scan;
2. asks the detection source for each robot's detections and segmentation;
3. hands the robots' frames (reported pose: with the scenario's ``pose_error`` when it
   is enabled; boxes; class map) to the map builder and steps it as the live node does
   (:class:`coopmap.mapping.cycle.CyclePolicy`: watermark, per-robot order, stale robots);
4. scores the builder against the ground truth after ``evaluation.warmup``: the
   localisation errors of the instances (every tick), the tracks for the MOT metrics
   (every tick), and the fused semantic map against the ground-truth map (every
   ``evaluation.map_every`` ticks);
   Beyond the paper: the instances' velocity errors, and the visibility of every body
   (how long it was out of every robot's view);
5. tells its observers (:mod:`coopmap.scenario.observers`: the GIF, the demo's bag, the
   live Foxglove view; none by default) what the tick did.

At the end it writes the outputs (see :func:`run_scenario`), tells the observers, and
returns a :class:`ScenarioResult`.
"""

from __future__ import annotations

import csv
import json
import math
import time
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from coopmap.boxes import Boxes
from coopmap.classes import CLASS_NAMES, DETECTION_ROBOT_ID
from coopmap.errors import ScenarioError
from coopmap.mapping import (
    LocalizationAccumulator,
    MapBuilder,
    MappingConfig,
    RobotFrame,
    StaticMap,
    for_display,
    localization_errors,
    map_scores,
    occupancy_to_grey,
    tracking_frame,
    tracking_metrics,
)
from coopmap.mapping.cycle import CyclePolicy
from coopmap.scenario.motion import PoseError
from coopmap.scenario.observers import GifSink, RunObserver, TickEvent, instance_picture
from coopmap.scenario.sources import DetectionSource
from coopmap.scenario.world import GroundTruth, World, WorldTick

__all__ = ["OUTPUT_FILES", "ScenarioResult", "check_goals", "jsonable", "run_scenario"]

OUTPUT_FILES: tuple[str, ...] = (
    "metrics.json",
    "report.md",
    "map_instance.png",
    "map_semantic.png",
    "map_semantic_gt.png",
    "map_occupancy.png",
    "tracks.csv",
    "errors.csv",
    "errors.png",
    "static_map.yaml",
    "static_map.pgm",
    "scenario.yaml",
)
"""Files every run with an output folder writes (observers may add more: ``run.gif``)."""


@dataclass
class ScenarioResult:
    """What :func:`run_scenario` measured and wrote.

    Attributes:
        metrics: the content of ``metrics.json``.
        out_dir: the output folder (None when nothing was written).
        files: name -> path of every written file.
        builder: the map builder after the last tick.
        final_truth: the ground truth at the last tick.
    """

    metrics: dict[str, Any]
    out_dir: Path | None
    files: dict[str, Path] = field(default_factory=dict)
    builder: MapBuilder | None = None
    final_truth: GroundTruth | None = None


@dataclass
class _Timer:
    samples: dict[str, list[float]] = field(default_factory=dict)

    def add(self, key: str, seconds: float) -> None:
        self.samples.setdefault(key, []).append(seconds)

    def summary(self) -> dict[str, dict[str, float]]:
        return {
            k: {
                "mean_ms": 1e3 * float(np.mean(v)),
                "median_ms": 1e3 * float(np.median(v)),
                "p95_ms": 1e3 * float(np.percentile(v, 95)),
                "max_ms": 1e3 * float(np.max(v)),
                "count": len(v),
            }
            for k, v in self.samples.items()
        }


class _Scorer:
    """The scores of one run, filled tick by tick (see the module docstring, step 4)."""

    def __init__(self, world: World) -> None:
        self.world = world
        self.ev = world.config.evaluation
        self.loc = LocalizationAccumulator(max_dist=self.ev.match_distance)
        # another fleet's robots: of the detection robots' class, left out of Table 3
        self.loc_robots = LocalizationAccumulator(
            exclude_classes=(), max_dist=self.ev.match_distance
        )
        self.mot: list[Any] = []
        self.pred_maps: list[np.ndarray] = []
        self.gt_maps: list[np.ndarray] = []
        self.errors: list[dict[str, float]] = []  # per tick: the paper's Figure 5
        self.speed: dict[int, list[float]] = {}  # |v - v_gt| per class, m/s
        self.seen: set[int] = set()
        self.visible_ticks: dict[int, int] = {}
        self.last_visible: dict[int, float] = {}
        self.longest_gap: dict[int, float] = {}  # s unseen by every robot between sightings

    def visibility(self, tick: WorldTick) -> None:
        """Which bodies some robot sees this tick (the oracle's rule)."""
        for i in tick.visible_ids():
            self.seen.add(i)
            self.visible_ticks[i] = self.visible_ticks.get(i, 0) + 1
            gap = tick.stamp - self.last_visible.get(i, tick.stamp) - self.world.dt
            self.longest_gap[i] = max(self.longest_gap.get(i, 0.0), gap)
            self.last_visible[i] = tick.stamp

    def score(self, tick: WorldTick, builder: MapBuilder) -> None:
        """Localisation, velocity and tracking every tick; the map every ``map_every``.

        Tracking counts the objects some robot has seen so far (an object never seen
        cannot be tracked); the detection robots are left out everywhere.
        """
        if tick.stamp < self.ev.warmup - 1e-9:
            return
        truth, instances = tick.truth, builder.instances
        objects = truth.objects[~truth.is_detection_robot]
        self.loc.update(instances, objects)
        others = objects.cls == DETECTION_ROBOT_ID
        if np.count_nonzero(others):
            fleet = [i for i in instances if i.cls == DETECTION_ROBOT_ID and not i.is_robot]
            self.loc_robots.update(fleet, objects[others])
        e = localization_errors(instances, objects, max_dist=self.ev.match_distance)
        self.errors.append(
            {"stamp": tick.stamp, **{k: e[k] for k in ("x_err", "y_err", "yaw_err", "matched")}}
        )
        self._velocity(instances, objects, truth.velocity[~truth.is_detection_robot])
        known = ~truth.is_detection_robot & np.isin(truth.objects.ids, sorted(self.seen))
        self.mot.append(tracking_frame(truth.objects[known], instances))
        if tick.index % self.ev.map_every == 0:
            self.pred_maps.append(builder.semantic_grid())
            self.gt_maps.append(self.world.gt_semantic(truth))

    def _velocity(self, instances: list[Any], objects: Boxes, velocity: np.ndarray) -> None:
        """|v - v_gt| of the instance of the same class nearest to each object (m/s)."""
        inst = [i for i in instances if not i.is_robot]
        if not inst or not len(objects):
            return
        xy = np.array([[i.x, i.y] for i in inst])
        cls = np.array([i.cls for i in inst])
        v = np.array([[i.vx, i.vy] for i in inst])
        for k in range(len(objects)):
            d = np.hypot(xy[:, 0] - objects.x[k], xy[:, 1] - objects.y[k])
            d[cls != objects.cls[k]] = np.inf
            j = int(np.argmin(d))
            if d[j] <= self.ev.match_distance:
                err = float(np.hypot(*(v[j] - velocity[k])))
                self.speed.setdefault(int(objects.cls[k]), []).append(err)

    def _other_robots(self) -> dict[str, Any] | None:
        """Localisation of the robots of the detection robots' class that are not of the
        fleet (another fleet's: actors, not in Table 3); None when the scenario has none."""
        acc = self.loc_robots
        if not acc.matched and not acc.missed:
            return None
        s = acc.summary()
        return {k: s[k] for k in ("x_err", "y_err", "yaw_err", "matched", "missed")}

    def metrics(self, builder: MapBuilder, truth: GroundTruth, n_ticks: int) -> dict[str, Any]:
        """The scores as ``metrics.json`` holds them."""
        if self.pred_maps:
            scores = map_scores(np.stack(self.pred_maps), np.stack(self.gt_maps))
            final = map_scores(self.pred_maps[-1], self.gt_maps[-1])
        else:  # shorter than the warm-up: score the last state
            scores = final = map_scores(builder.semantic_grid(), self.world.gt_semantic(truth))
        speeds = [e for v in self.speed.values() for e in v]
        return {
            "map": {**scores, "snapshots": len(self.pred_maps) or 1, "final": final},
            "localization": self.loc.summary(),
            "localization_other_robots": self._other_robots(),
            "velocity": {
                "speed_err": float(np.mean(speeds)) if speeds else 0.0,
                "per_class": {
                    CLASS_NAMES[c]: float(np.mean(v)) for c, v in sorted(self.speed.items())
                },
            },
            "tracking": tracking_metrics(self.mot, max_dist=self.ev.match_distance)
            if self.mot
            else {},
            "visibility": {
                b.name: {
                    "fraction": round(self.visible_ticks.get(b.world_id, 0) / n_ticks, 3),
                    "longest_gap_s": round(self.longest_gap.get(b.world_id, 0.0), 3),
                }
                for b in self.world.bodies
            },
        }


def _frames(
    world: World,
    tick: WorldTick,
    source: DetectionSource,
    timer: _Timer,
    pose_errors: list[PoseError],
) -> list[RobotFrame]:
    """Every robot's frame of this tick from the detection source (at its reported pose)."""
    frames = []
    for k, scan in enumerate(tick.scans):
        t0 = time.perf_counter()
        boxes, class_map = source.detect(scan)
        timer.add("detect_frame", time.perf_counter() - t0)
        w, length, _ = world.bodies[k].mesh(tick.stamp)[3]
        pose = pose_errors[k].apply(scan.pose, scan.stamp)
        frames.append(
            RobotFrame(
                scan.robot,
                scan.stamp,
                pose,
                boxes,
                class_map,
                source.geometry,
                9,
                (w, length),
                world.robot_specs[k].sensor_offset,
            )
        )
    return frames


def _final_classes(builder: MapBuilder, world: World) -> dict[str, Any]:
    """The classes of the final instance table and those absent from the scenario."""
    present = {b.class_id for b in world.bodies if not b.is_detection_robot}
    final = [i for i in builder.instances if not i.is_robot]
    names = sorted({CLASS_NAMES[i.cls] for i in final})
    phantom = sorted({CLASS_NAMES[i.cls] for i in final if i.cls not in present})
    return {"instances": len(final), "classes": names, "phantom_classes": phantom}


class _Run:
    """The state of one run between its ticks: builder, cycle policy, scores, observers."""

    def __init__(
        self,
        world: World,
        source: DetectionSource,
        builder: MapBuilder,
        observers: Sequence[RunObserver],
    ) -> None:
        self.world, self.source, self.builder = world, source, builder
        self.observers = list(observers)
        self.policy = CyclePolicy(world.robot_names, builder.config.cycle)
        cfg = world.config
        self.pose_errors = [
            PoseError(cfg.pose_error, world.seed, k) for k in range(len(world.robot_names))
        ]
        self.timer = _Timer()
        self.scorer = _Scorer(world)
        self.track_rows: list[dict[str, Any]] = []
        self.truth: GroundTruth | None = None

    def run(self, duration: float, progress: bool) -> float:
        """Every tick of ``duration`` s; returns the wall time, s."""
        from tqdm import tqdm

        n_ticks = round(duration / self.world.dt)
        name = f"{self.world.config.name} [{self.source.name}]"
        t_start = time.perf_counter()
        ticks = self.world.ticks(duration, segmentation=self.source.needs_segmentation)
        with tqdm(total=n_ticks, desc=name, unit="tick", disable=not progress) as bar:
            while True:
                t0 = time.perf_counter()
                tick = next(ticks, None)  # 1. simulate
                if tick is None:
                    break
                self.timer.add("simulate_tick", time.perf_counter() - t0)
                self.tick(tick)
                bar.update(1)
        return time.perf_counter() - t_start

    def tick(self, tick: WorldTick) -> None:
        """Detect, fuse, score one tick; then tell the observers."""
        builder, timer = self.builder, self.timer
        self.truth = tick.truth
        self.scorer.visibility(tick)
        frames = _frames(self.world, tick, self.source, timer, self.pose_errors)  # 2. detect
        for frame in frames:
            if builder.submit(frame):
                self.policy.received(frame.robot, frame.stamp)
        t0 = time.perf_counter()
        steps = self.policy.steps(tick.stamp)  # 3. fuse
        for t in steps:
            builder.step(t)
        timer.add("builder_step", time.perf_counter() - t0)
        t0 = time.perf_counter()
        self.scorer.score(tick, builder)  # 4. score
        self.track_rows += [{"stamp": round(tick.stamp, 3), **row} for row in builder.table()]
        timer.add("evaluate", time.perf_counter() - t0)
        if self.observers:  # 5. observers (GIF, bag, live view)
            t0 = time.perf_counter()
            event = TickEvent(self.world, tick, frames, builder, steps)
            for observer in self.observers:
                observer.on_tick(event)
            timer.add("observers", time.perf_counter() - t0)

    def metrics(self, duration: float, wall: float) -> dict[str, Any]:
        """The content of ``metrics.json``."""
        world, builder, cfg = self.world, self.builder, self.world.config
        if self.truth is None:
            raise ScenarioError(f"duration {duration} s gives no tick at {cfg.rate_hz} Hz")
        n_ticks = round(duration / world.dt)
        metrics: dict[str, Any] = {
            "scenario": cfg.name,
            "source": self.source.name,
            "seed": world.seed,
            "duration_s": duration,
            "ticks": n_ticks,
            "robots": world.robot_names,
            "classes": [
                CLASS_NAMES[c]
                for c in sorted({b.class_id for b in world.bodies if not b.is_detection_robot})
            ],
            "pose_error": cfg.pose_error.model_dump(),
            **self.scorer.metrics(builder, self.truth, n_ticks),
            "final_table": _final_classes(builder, world),
            "builder": dict(builder.stats),
            "timings": {**self.timer.summary(), "wall_s": wall},
        }
        metrics["goals"] = check_goals(metrics)
        return metrics


def _observers(observers: Sequence[RunObserver], gif: bool | None) -> list[RunObserver]:
    """``observers`` plus a :class:`GifSink` for the deprecated ``gif=True``."""
    out = list(observers)
    if gif is not None:
        warnings.warn(
            "run_scenario(gif=...) is deprecated: pass observers=[GifSink()] for run.gif",
            DeprecationWarning,
            stacklevel=3,
        )
        if gif and not any(isinstance(o, GifSink) for o in out):
            out.append(GifSink())
    return out


def run_scenario(
    world: World,
    source: DetectionSource,
    out_dir: str | Path | None = None,
    mapping_config: MappingConfig | None = None,
    duration: float | None = None,
    progress: bool = True,
    observers: Sequence[RunObserver] = (),
    gif: bool | None = None,
) -> ScenarioResult:
    """Simulate ``world``, detect with ``source``, fuse with the map builder, score.

    Args:
        world: the scenario's world.
        source: the detection source (``oracle`` or ``cnn``).
        out_dir: folder for the outputs (created); None writes nothing.
        mapping_config: the builder's thresholds (default ``configs/mapping/default``).
        duration: simulated seconds (default the scenario's).
        progress: show a tqdm bar.
        observers: watchers of the run (:mod:`coopmap.scenario.observers`): each one's
            ``on_tick`` once per tick, ``on_finish`` once at the end; none by default.
        gif: deprecated: True adds a :class:`~coopmap.scenario.observers.GifSink`
            (``run.gif``); False or None adds nothing.

    Returns:
        The :class:`ScenarioResult`. With ``out_dir`` it holds ``metrics.json``,
        ``report.md`` (the paper's Table 3 with its figures beside ours),
        ``map_instance.png``, ``map_semantic.png``, ``map_semantic_gt.png``,
        ``map_occupancy.png``, ``tracks.csv`` (the instance table at every tick),
        ``errors.csv`` / ``errors.png`` (the localisation errors over time, the paper's
        Figure 5), ``static_map.yaml`` / ``.pgm`` (map_server), ``scenario.yaml`` (the
        scenario as run: its seed, duration and pose error; ``--scenario`` reads it
        back) and what the observers write (``run.gif`` with a GifSink).
    """
    from coopmap.mapping.config import load_mapping_config

    observers = _observers(observers, gif)
    duration = world.config.duration if duration is None else float(duration)
    if not duration > 0:
        raise ScenarioError(f"duration must be > 0 s, got {duration!r}")
    out = Path(out_dir) if out_dir is not None else None
    files: dict[str, Path] = {}
    static_map = _static_map(world, out, files)
    builder = MapBuilder(static_map, mapping_config or load_mapping_config())
    run = _Run(world, source, builder, observers)
    wall = run.run(duration, progress)
    metrics = run.metrics(duration, wall)
    result = ScenarioResult(metrics, out, files, builder, run.truth)
    if out is not None:
        _write_outputs(result, world, static_map, run.track_rows, run.scorer.errors)
    for observer in observers:
        observer.on_finish(result)
    return result


def _static_map(world: World, out: Path | None, files: dict[str, Path]) -> StaticMap:
    """The hall's static map; with ``out`` saved there (map_server files) and read back,
    as a ROS node would get it."""
    if out is None:
        return world.static_map
    out.mkdir(parents=True, exist_ok=True)
    files["static_map.yaml"] = out / "static_map.yaml"
    files["static_map.pgm"] = out / "static_map.pgm"
    world.static_map.save(files["static_map.yaml"])
    files["scenario.yaml"] = out / "scenario.yaml"
    _write_scenario(world, files["scenario.yaml"])
    return StaticMap.from_yaml(files["static_map.yaml"])


def _write_scenario(world: World, path: Path) -> None:
    """The scenario as this run uses it (a ``random:<seed>`` hall written out; the
    world's seed in place of the file's), readable by ``load_scenario_config``."""
    import yaml

    data = world.config.model_dump(mode="json", exclude_none=True)  # (None = the default)
    data["seed"] = world.seed
    text = f"# the scenario of this run (coopmap map), {world.config.name}\n"
    path.write_text(text + yaml.safe_dump(data, sort_keys=False, default_flow_style=None))


def check_goals(m: dict[str, Any]) -> dict[str, dict[str, Any]]:
    """The issue's goals for oracle detections and whether this run meets them (a
    localisation goal needs at least one matched instance)."""
    loc, trk = m["localization"], m["tracking"]
    matched = loc.get("matched", sum(r["samples"] for r in loc["per_class"].values())) > 0
    table = {
        "map.mean_iou >= 0.80": (m["map"]["mean_iou"], m["map"]["mean_iou"] >= 0.80),
        "localization.x_err <= 0.03 m": (loc["x_err"], matched and loc["x_err"] <= 0.03),
        "localization.y_err <= 0.03 m": (loc["y_err"], matched and loc["y_err"] <= 0.03),
        "localization.yaw_err <= 0.10 rad": (loc["yaw_err"], matched and loc["yaw_err"] <= 0.10),
    }
    if trk:
        table["tracking.id_switches == 0"] = (trk["id_switches"], trk["id_switches"] == 0)
        table["tracking.mota >= 0.85"] = (trk["mota"], trk["mota"] >= 0.85)
    if "final_table" in m:
        phantom = m["final_table"]["phantom_classes"]
        table["final table: no instance of a class the scenario lacks"] = (
            len(phantom),
            not phantom,
        )
    return {k: {"value": v, "met": bool(ok)} for k, (v, ok) in table.items()}


def jsonable(x: Any) -> Any:
    """``x`` with numpy scalars as Python numbers and non-finite floats as None (JSON)."""
    if isinstance(x, dict):
        return {str(k): jsonable(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [jsonable(v) for v in x]
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


def _write_outputs(
    result: ScenarioResult,
    world: World,
    static_map: StaticMap,
    track_rows: list[dict[str, Any]],
    errors: list[dict[str, float]],
) -> None:
    """The report, metrics.json, the map PNGs, tracks.csv and errors.csv / errors.png."""
    from coopmap.report import write_scenario_report
    from coopmap.viz import error_plot, save_png

    out, files = result.out_dir, result.files
    assert out is not None
    for name, img in _map_pictures(result, world, static_map).items():
        files[name] = save_png(out / name, img)
    files["tracks.csv"] = _write_csv(out / "tracks.csv", track_rows)
    fields = ["stamp", "x_err", "y_err", "yaw_err", "matched"]
    files["errors.csv"] = _write_csv(out / "errors.csv", errors, fields)
    if errors:
        files["errors.png"] = save_png(out / "errors.png", error_plot(errors))
    files["report.md"] = out / "report.md"
    files["report.md"].write_text(write_scenario_report(result.metrics))
    files["metrics.json"] = out / "metrics.json"
    files["metrics.json"].write_text(json.dumps(jsonable(result.metrics), indent=2))


def _write_csv(path: Path, rows: Sequence[dict[str, Any]], fields: list[str] | None = None) -> Path:
    """``rows`` as CSV (header: ``fields`` or the first row's keys; no header when empty)."""
    with path.open("w", newline="") as fh:
        names = fields or (list(rows[0]) if rows else None)
        if names is not None:
            writer = csv.DictWriter(fh, fieldnames=names)
            writer.writeheader()
            writer.writerows(rows)
    return path


def _map_pictures(
    result: ScenarioResult, world: World, static_map: StaticMap
) -> dict[str, np.ndarray]:
    """The final maps as framed pictures: instance, semantic, ground truth, occupancy."""
    from coopmap.classes import seg_palette
    from coopmap.viz import map_picture

    builder, truth = result.builder, result.final_truth
    assert builder is not None and truth is not None
    classes = sorted({b.class_id for b in world.bodies})
    stamp = truth.stamp
    inst = instance_picture(builder, static_map)
    sem = for_display(builder.render("semantic"))
    # the ground-truth semantic map drawn like the fused one: class colours over the static map
    gt = world.gt_semantic(truth)
    grey = for_display(occupancy_to_grey(static_map.occupancy))
    gt_rgb = np.repeat(
        np.where(grey == 0, 40, np.where(grey == 254, 255, 160)).astype(np.uint8)[..., None], 3, 2
    )
    gt_disp = for_display(gt)
    gt_rgb[gt_disp > 0] = seg_palette()[gt_disp[gt_disp > 0]]
    occ = occupancy_to_grey(for_display(builder.render("occupancy")))
    return {
        "map_instance.png": map_picture(inst, static_map, "instance", stamp=stamp),
        "map_semantic.png": map_picture(sem, static_map, "semantic", classes, stamp),
        "map_semantic_gt.png": map_picture(gt_rgb, static_map, "truth", classes, stamp),
        "map_occupancy.png": map_picture(occ, static_map, "occupancy", stamp=stamp),
    }
