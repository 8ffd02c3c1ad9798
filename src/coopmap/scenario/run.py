"""Run a scenario through a detection source and the map builder, and score it.

:func:`run_scenario` is the loop the ``coopmap map`` command, the demo and the ROS
scenario player share. Per tick (10 Hz) it

1. simulates the world: ground truth and every detection robot's LiDAR scan;
2. asks the detection source for each robot's detections and segmentation;
3. hands the robots' frames (pose, boxes, class map) to the map builder and steps it;
4. scores the builder against the ground truth after ``evaluation.warmup``: the
   localisation errors of the instances (every tick), the tracks for the MOT metrics
   (every tick), and the fused semantic map against the ground-truth map (every
   ``evaluation.map_every`` ticks);
5. keeps a GIF frame of the fused instance map every ``evaluation.gif_every`` ticks.

At the end it writes the outputs (see :func:`run_scenario`) and returns a
:class:`ScenarioResult`.
"""

from __future__ import annotations

import csv
import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from coopmap.errors import ScenarioError
from coopmap.mapping import (
    LocalizationAccumulator,
    MapBuilder,
    MappingConfig,
    RobotFrame,
    StaticMap,
    draw_labels,
    for_display,
    map_scores,
    occupancy_to_grey,
    tracking_frame,
    tracking_metrics,
)
from coopmap.scenario.sources import DetectionSource
from coopmap.scenario.world import GroundTruth, World, WorldTick

__all__ = ["OUTPUT_FILES", "ScenarioResult", "run_scenario"]

OUTPUT_FILES: tuple[str, ...] = (
    "metrics.json",
    "report.md",
    "map_instance.png",
    "map_semantic.png",
    "map_semantic_gt.png",
    "map_occupancy.png",
    "tracks.csv",
    "static_map.yaml",
    "static_map.pgm",
)
"""Files every run writes (``run.gif`` too, unless switched off)."""

GIF_SCALE = 2  # display pixels per map cell in the GIF and the instance PNG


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
                "p95_ms": 1e3 * float(np.percentile(v, 95)),
                "max_ms": 1e3 * float(np.max(v)),
                "count": len(v),
            }
            for k, v in self.samples.items()
        }


def _frames(
    world: World, tick: WorldTick, source: DetectionSource, timer: _Timer
) -> list[RobotFrame]:
    """Every robot's frame of this tick from the detection source."""
    frames = []
    for k, scan in enumerate(tick.scans):
        t0 = time.perf_counter()
        boxes, class_map = source.detect(scan)
        timer.add("detect_frame", time.perf_counter() - t0)
        w, length, _ = world.bodies[k].mesh(tick.stamp)[3]
        frames.append(
            RobotFrame(
                scan.robot, scan.stamp, scan.pose, boxes, class_map, source.geometry, 9, (w, length)
            )
        )
    return frames


def _gif_frame(builder: MapBuilder, static_map: StaticMap, stamp: float) -> np.ndarray:
    """The fused instance map in display orientation, ids written on the instances."""
    from PIL import Image, ImageDraw

    img = for_display(builder.render("instance"))
    img = np.repeat(np.repeat(img, GIF_SCALE, axis=0), GIF_SCALE, axis=1)
    inst = builder.instances
    if inst:
        xy = np.array([[i.x, i.y] for i in inst])
        texts = [i.robot if i.is_robot and i.robot else str(i.id) for i in inst]
        img = draw_labels(img, static_map, xy, texts, scale=GIF_SCALE)
    pil = Image.fromarray(img)
    ImageDraw.Draw(pil).text((4, 4), f"t = {stamp:5.1f} s", fill=(0, 0, 0))
    return np.asarray(pil)


def _seen_so_far(truth: GroundTruth, seen: set[int]) -> Any:
    """Ground-truth objects (detection robots left out) seen by some robot so far."""
    b = truth.objects
    keep = ~truth.is_detection_robot & np.isin(b.ids, sorted(seen))
    return b[keep]


def run_scenario(
    world: World,
    source: DetectionSource,
    out_dir: str | Path | None = None,
    mapping_config: MappingConfig | None = None,
    duration: float | None = None,
    gif: bool = True,
    progress: bool = True,
) -> ScenarioResult:
    """Simulate ``world``, detect with ``source``, fuse with the map builder, score.

    Args:
        world: the scenario's world.
        source: the detection source (``oracle`` or ``cnn``).
        out_dir: folder for the outputs (created); None writes nothing.
        mapping_config: the builder's thresholds (default ``configs/mapping/default``).
        duration: simulated seconds (default the scenario's).
        gif: write ``run.gif``.
        progress: show a tqdm bar.

    Returns:
        The :class:`ScenarioResult`. With ``out_dir`` it holds ``metrics.json``,
        ``report.md`` (the paper's Table 3 with its figures beside ours),
        ``map_instance.png``, ``map_semantic.png``, ``map_semantic_gt.png``,
        ``map_occupancy.png``, ``tracks.csv`` (the instance table at every tick),
        ``static_map.yaml`` / ``.pgm`` (map_server) and ``run.gif``.
    """
    from tqdm import tqdm

    from coopmap.mapping.config import load_mapping_config
    from coopmap.scenario.report import write_report

    cfg = world.config
    ev = cfg.evaluation
    duration = cfg.duration if duration is None else float(duration)
    if duration <= 0:
        raise ScenarioError(f"duration must be > 0 s, got {duration!r}")
    out = Path(out_dir) if out_dir is not None else None
    files: dict[str, Path] = {}
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
        files["static_map.yaml"] = out / "static_map.yaml"
        files["static_map.pgm"] = out / "static_map.pgm"
        world.static_map.save(files["static_map.yaml"])
        static_map = StaticMap.from_yaml(files["static_map.yaml"])  # as a ROS node would
    else:
        static_map = world.static_map
    builder = MapBuilder(static_map, mapping_config or load_mapping_config())

    timer = _Timer()
    loc = LocalizationAccumulator(max_dist=ev.match_distance)
    mot_frames = []
    pred_maps, gt_maps = [], []
    gif_frames: list[np.ndarray] = []
    track_rows: list[dict[str, Any]] = []
    seen: set[int] = set()
    visible_ticks: dict[int, int] = {}
    last_visible: dict[int, float] = {}
    longest_gap: dict[int, float] = {}  # s unseen by every robot between two sightings
    n_ticks = round(duration / world.dt)
    truth: GroundTruth | None = None
    t_start = time.perf_counter()
    ticks = world.ticks(duration, segmentation=source.needs_segmentation)
    bar = tqdm(total=n_ticks, desc=f"{cfg.name} [{source.name}]", unit="tick", disable=not progress)
    while True:
        t0 = time.perf_counter()
        tick = next(ticks, None)
        if tick is None:
            break
        timer.add("simulate_tick", time.perf_counter() - t0)
        truth = tick.truth
        vis = tick.visible_ids()
        seen |= vis
        for i in vis:
            visible_ticks[i] = visible_ticks.get(i, 0) + 1
            gap = tick.stamp - last_visible.get(i, tick.stamp) - world.dt
            longest_gap[i] = max(longest_gap.get(i, 0.0), gap)
            last_visible[i] = tick.stamp

        for frame in _frames(world, tick, source, timer):
            builder.submit(frame)
        t0 = time.perf_counter()
        builder.step(tick.stamp)
        timer.add("builder_step", time.perf_counter() - t0)

        t0 = time.perf_counter()
        instances = builder.instances
        track_rows += [{"stamp": round(tick.stamp, 3), **row} for row in builder.table()]
        if tick.stamp >= ev.warmup - 1e-9:
            loc.update(instances, truth.objects[~truth.is_detection_robot])
            mot_frames.append(tracking_frame(_seen_so_far(truth, seen), instances))
            if tick.index % ev.map_every == 0:
                pred_maps.append(builder.semantic_grid())
                gt_maps.append(world.gt_semantic(truth))
        if gif and out is not None and tick.index % ev.gif_every == 0:
            gif_frames.append(_gif_frame(builder, static_map, tick.stamp))
        timer.add("evaluate", time.perf_counter() - t0)
        bar.update(1)
    bar.close()
    if truth is None:
        raise ScenarioError(f"duration {duration} s gives no tick at {cfg.rate_hz} Hz")
    wall = time.perf_counter() - t_start

    if pred_maps:
        scores = map_scores(np.stack(pred_maps), np.stack(gt_maps))
        final = map_scores(pred_maps[-1], gt_maps[-1])
    else:  # shorter than the warm-up: score the last state
        scores = final = map_scores(builder.semantic_grid(), world.gt_semantic(truth))
    names = {b.world_id: b.name for b in world.bodies}
    metrics: dict[str, Any] = {
        "scenario": cfg.name,
        "source": source.name,
        "seed": world.seed,
        "duration_s": duration,
        "ticks": n_ticks,
        "robots": world.robot_names,
        "map": {**scores, "snapshots": len(pred_maps) or 1, "final": final},
        "localization": loc.summary(),
        "tracking": tracking_metrics(mot_frames, max_dist=ev.match_distance) if mot_frames else {},
        "visibility": {
            names[b.world_id]: {
                "fraction": round(visible_ticks.get(b.world_id, 0) / n_ticks, 3),
                "longest_gap_s": round(longest_gap.get(b.world_id, 0.0), 3),
            }
            for b in world.bodies
        },
        "builder": dict(builder.stats),
        "timings": {**timer.summary(), "wall_s": wall},
    }
    metrics["goals"] = _goals(metrics)
    result = ScenarioResult(metrics, out, files, builder, truth)
    if out is not None:
        _write_outputs(result, world, static_map, gif_frames, track_rows, truth)
        files["report.md"] = out / "report.md"
        files["report.md"].write_text(write_report(metrics))
        files["metrics.json"] = out / "metrics.json"
        files["metrics.json"].write_text(json.dumps(_jsonable(metrics), indent=2))
    return result


def _goals(m: dict[str, Any]) -> dict[str, dict[str, Any]]:
    """The issue's goals for oracle detections and whether this run meets them."""
    loc, trk = m["localization"], m["tracking"]
    goals = {
        "map.mean_iou >= 0.80": (m["map"]["mean_iou"], m["map"]["mean_iou"] >= 0.80),
        "localization.x_err <= 0.03 m": (loc["x_err"], loc["x_err"] <= 0.03),
        "localization.y_err <= 0.03 m": (loc["y_err"], loc["y_err"] <= 0.03),
        "localization.yaw_err <= 0.10 rad": (loc["yaw_err"], loc["yaw_err"] <= 0.10),
    }
    if trk:
        goals["tracking.id_switches == 0"] = (trk["id_switches"], trk["id_switches"] == 0)
    return {k: {"value": v, "met": bool(ok)} for k, (v, ok) in goals.items()}


def _jsonable(x: Any) -> Any:
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


def _write_outputs(
    result: ScenarioResult,
    world: World,
    static_map: StaticMap,
    gif_frames: list[np.ndarray],
    track_rows: list[dict[str, Any]],
    truth: GroundTruth,
) -> None:
    """The map PNGs, the GIF and tracks.csv of a finished run."""
    from coopmap.classes import seg_palette
    from coopmap.viz import save_png

    out, files, builder = result.out_dir, result.files, result.builder
    assert out is not None and builder is not None
    inst = for_display(builder.render("instance"))
    inst = np.repeat(np.repeat(inst, GIF_SCALE, axis=0), GIF_SCALE, axis=1)
    instances = builder.instances
    if instances:
        xy = np.array([[i.x, i.y] for i in instances])
        texts = [i.robot if i.is_robot and i.robot else f"{i.id}" for i in instances]
        inst = draw_labels(inst, static_map, xy, texts, scale=GIF_SCALE)
    files["map_instance.png"] = save_png(out / "map_instance.png", inst)
    files["map_semantic.png"] = save_png(
        out / "map_semantic.png", for_display(builder.render("semantic"))
    )
    # the ground-truth semantic map drawn like the fused one: class colours over the static map
    gt = world.gt_semantic(truth)
    grey = for_display(occupancy_to_grey(static_map.occupancy))
    gt_rgb = np.repeat(
        np.where(grey == 0, 40, np.where(grey == 254, 255, 160)).astype(np.uint8)[..., None], 3, 2
    )
    gt_disp = for_display(gt)
    gt_rgb[gt_disp > 0] = seg_palette()[gt_disp[gt_disp > 0]]
    files["map_semantic_gt.png"] = save_png(out / "map_semantic_gt.png", gt_rgb)
    files["map_occupancy.png"] = save_png(
        out / "map_occupancy.png", occupancy_to_grey(for_display(builder.render("occupancy")))
    )
    files["tracks.csv"] = out / "tracks.csv"
    with files["tracks.csv"].open("w", newline="") as fh:
        if track_rows:
            writer = csv.DictWriter(fh, fieldnames=list(track_rows[0]))
            writer.writeheader()
            writer.writerows(track_rows)
    if gif_frames:
        import imageio.v3 as iio

        files["run.gif"] = out / "run.gif"
        period = world.dt * world.config.evaluation.gif_every
        iio.imwrite(files["run.gif"], np.stack(gif_frames), duration=int(1000 * period / 2), loop=0)
