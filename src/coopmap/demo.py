"""The demo: the whole system on its embedded default, written up as one report.

:func:`run_demo` runs, in order:

1. check: the model file, the real scan, the ROS 2 wheels (without them: the same core
   in-process, and the report says so);
2. load: the shipped network as a :class:`~coopmap.detect.Detector` (exported to ONNX
   once; onnxruntime is about twice as fast as PyTorch on a CPU);
3. Table 1: a fresh synthetic test split generated in-process
   (:func:`coopmap.sim.generate.make_sample`), scored by
   :func:`coopmap.evaluate.evaluate_split`;
4. Table 3: the scenario (paper1: three robots) composed from the shared parts: its
   world, the ``cnn`` source through the ROS 2 message path (:class:`DemoSource` over
   :func:`coopmap.messages.message_path`: PointCloud2 -> points -> BEV -> CNN ->
   PoseArray + Image -> RobotFrame), :func:`coopmap.scenario.run_scenario` (the map
   builder and its cycle policy, scored), and its observers: the GIF
   (:class:`~coopmap.scenario.observers.GifSink`) and the MCAP bag of every topic
   (:class:`~coopmap.ros.bag_sink.BagSink`); tracking and localisation against the
   ground truth;
5. the real Hesai XT-32 scan through the same network, its floor and tilt estimated;
6. pictures (per-robot BEV frames, maps, the GIF of the run) and the report
   (``report.md`` + ``report.html``, :mod:`coopmap.report.demo`).
"""

from __future__ import annotations

import csv
import importlib.metadata
import math
import platform
import shutil
import tempfile
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
from pydantic import Field

from coopmap.boxes import Boxes
from coopmap.config import StrictModel, load_config, preset_path
from coopmap.errors import CoopmapError, DatasetError, ModelError
from coopmap.scenario.sources import CnnSource

if TYPE_CHECKING:
    from coopmap.ros.bag_sink import BagSink

__all__ = [
    "BAG_NAME",
    "DemoConfig",
    "DemoResult",
    "DemoSource",
    "Snapshot",
    "load_demo_config",
    "run_demo",
]

BAG_NAME = "demo_bag"
"""The rosbag2 folder of the demo (``<out>/demo_bag/demo_bag.mcap``)."""


class DemoConfig(StrictModel):
    """What the demo runs (preset ``configs/demo/default.yaml``)."""

    scenario: str = "paper1"
    """Scenario name or YAML file (:func:`coopmap.scenario.load_scenario`)."""
    duration: float = Field(default=10.0, gt=0)
    """Simulated seconds of the scenario."""
    samples: int = Field(default=80, ge=1)
    """Fresh synthetic test samples for Table 1."""
    test_seed: int = 2026
    """Seed of the test split (its scenes never meet the training split's)."""
    backend: Literal["onnx", "torch"] = "onnx"
    threads: int = Field(default=2, ge=1)
    """CPU threads of the network."""
    score_threshold: float = Field(default=0.3, ge=0, le=1)
    snapshot_time: float | None = None
    """Stamp (s) of the per-robot frames in the report; None: the middle of the run."""
    map_every: int = Field(default=1, ge=1)
    """Ticks between the map messages of the bag (/map, /map_semantic, ...)."""
    points_every: int = Field(default=5, ge=1)
    """Ticks between the clouds of the bag (/<robot>/points: ~1 MB per scan; every other
    topic has every tick)."""
    real_scan: str = "xt32_office.pcd"
    """The real scan: an absolute path, or the name of a packaged scan (``coopmap.paths.real_scans_dir``)."""
    gif: bool = True


def load_demo_config(path: str | Path | None = None) -> DemoConfig:
    """The demo configuration in ``path`` (default: the ``default`` demo preset)."""
    return load_config(DemoConfig, path or preset_path("default", "demo"))


@dataclass
class Snapshot:
    """One robot's detector input and output at one tick (a report picture).

    Attributes:
        robot: the robot's name. stamp: s.
        bev: (3, H, W) float32 network input.
        boxes: detections, sensor frame. truth: the visible ground-truth boxes, sensor frame.
        class_map: (h, w) uint8 predicted segmentation on the output grid.
    """

    robot: str
    stamp: float
    bev: np.ndarray
    boxes: Boxes
    truth: Boxes
    class_map: np.ndarray


@dataclass
class DemoResult:
    """What :func:`run_demo` measured and wrote.

    Attributes:
        out_dir: the output folder. files: name -> path of every report file.
        config: the configuration that ran. weights: the model file.
        ros: True when the ROS 2 message path ran (and the bag was written).
        notes: what fell back or was left out, in words (also in the report).
        evaluation: Table 1 (:class:`coopmap.evaluate.EvalResult`).
        scenario: Table 3 (:class:`coopmap.scenario.ScenarioResult`).
        stages: Table 4: mean seconds per scan (per cycle for "aggregation").
        steps: wall seconds of each demo step.
        real: summary of the real scan (points, detections per class).
    """

    out_dir: Path
    files: dict[str, Path]
    config: DemoConfig
    weights: Path
    ros: bool
    notes: list[str]
    evaluation: Any
    scenario: Any
    stages: dict[str, float]
    steps: dict[str, float]
    real: dict[str, Any] = field(default_factory=dict)

    @property
    def wall_s(self) -> float:
        return sum(self.steps.values())


# --------------------------------------------------------------------------- the source
class DemoSource(CnnSource):
    """The ``cnn`` detection source of the demo, through the ROS 2 nodes' message path.

    With ``ros`` each scan takes the path of the live system,
    :func:`coopmap.messages.message_path`: the scenario player's PointCloud2 -> the
    detector node's conversion to points (timed: Table 4's first column) ->
    :class:`~coopmap.detect.Detector` -> the detector node's PoseArray (the paper's
    encoding) + mono8 Image -> decoded as the map builder node decodes them -> returned to
    :func:`~coopmap.scenario.run_scenario`; a ``recorder``
    (:class:`coopmap.ros.bag_sink.BagSink`) gets every scan's messages. Without ``ros``
    the detector runs on the scan's array directly.

    Args:
        detector: the detector (``keep_bev=True`` for :attr:`snapshots`).
        ros: take the message path (needs the ROS 2 wheels).
        recorder: writes each scan's messages (or None).
        snapshot_time: keep every robot's frame nearest to this stamp (s).
    """

    def __init__(
        self,
        detector: Any,
        ros: bool,
        recorder: BagSink | None = None,
        snapshot_time: float | None = None,
    ) -> None:
        super().__init__(detector=detector)
        self.ros, self.recorder, self.snapshot_time = ros, recorder, snapshot_time
        self.snapshots: dict[str, Snapshot] = {}

    def detect(self, scan: Any) -> tuple[Boxes, np.ndarray]:
        from coopmap.messages import message_path

        if self.ros:
            p = message_path(
                self.detector, scan.robot, scan.points, scan.pose, scan.stamp, region=self.geometry
            )
            det, timings = p.detection, p.timings
            boxes, class_map = p.frame.detections, p.frame.class_map  # as the map builder gets them
            if self.recorder is not None:
                self.recorder.record(scan.robot, scan.pose, p)
        else:
            det = self.detector(scan.points)
            boxes, class_map, timings = det.boxes, det.segmentation, dict(det.timings)
        self.timings.append(timings)
        self._keep_snapshot(scan, det)
        return boxes, class_map

    def _keep_snapshot(self, scan: Any, det: Any) -> None:
        if self.snapshot_time is None or det.bev is None:
            return
        old = self.snapshots.get(scan.robot)
        if old is None or abs(scan.stamp - self.snapshot_time) < abs(
            old.stamp - self.snapshot_time
        ):
            self.snapshots[scan.robot] = Snapshot(
                scan.robot, scan.stamp, det.bev, det.boxes, scan.visible, det.class_map
            )


# --------------------------------------------------------------------------- the steps
Say = Callable[[str], None]


def _check(
    weights: str | Path | None, ros: bool | None, cfg: DemoConfig
) -> tuple[Path, Path, bool, list[str]]:
    """Step 1: the model file, the real scan, the ROS 2 wheels; returns them and notes."""
    from coopmap.paths import models_dir, real_scan
    from coopmap.ros import ros_available

    notes: list[str] = []
    path = Path(weights) if weights is not None else models_dir() / "coopmap_fast.pt"
    if not path.is_file():
        raise ModelError(
            f"model file {path} does not exist"
            + (
                " (the shipped model; train one with `coopmap train --data data/sim --out "
                "runs/ship --config cpu_ship` and copy runs/ship/best.pt "
                "there, or pass --weights FILE)"
                if weights is None
                else ""
            )
        )
    real = Path(cfg.real_scan)
    if not real.is_absolute():
        real = real_scan(real.name)
    if not real.is_file():
        raise DatasetError(f"the real scan {real} does not exist (demo config real_scan)")
    have_ros = ros_available()
    if ros and not have_ros:
        raise CoopmapError(
            "--ros asks for the ROS 2 message path, but the ROS 2 wheels (rclpy, message "
            "packages) are not installed: pip install -e '.[ros]', or pass --no-ros"
        )
    use_ros = have_ros if ros is None else ros
    if not use_ros:
        why = "the ROS 2 wheels are not installed" if not have_ros else "--no-ros was given"
        notes.append(
            f"ROS 2: {why}, so the same core ran in-process without the message path; "
            "no bag was written and Table 4 has no PointCloud2 conversion."
        )
    return path, real, use_ros, notes


def _load_detectors(weights: Path, cfg: DemoConfig, tmp: Path) -> tuple[Any, Any, dict[str, Any]]:
    """Step 2: the simulated scans' detector, the real scan's (floor estimated) one, the
    model card (from the checkpoint's meta)."""
    from coopmap.detect import Detector
    from coopmap.model import export_onnx, load_checkpoint

    kw: dict[str, Any] = {"score_threshold": cfg.score_threshold, "threads": cfg.threads}
    if weights.suffix == ".onnx" or cfg.backend == "onnx":
        onnx = weights
        card = {"file": str(weights)}
        if weights.suffix != ".onnx":
            model, meta = load_checkpoint(weights)
            card = _model_card(weights, model, meta)
            onnx = export_onnx(model, tmp / "model.onnx")  # once, for both detectors
        sim, real = Detector(onnx, ground="fixed", **kw), Detector(onnx, ground="auto", **kw)
        if weights.suffix == ".onnx":
            card.update(preset="(onnx)", grid=f"{sim.geometry.rows} x {sim.geometry.cols}")
        return sim, real, card
    model, meta = load_checkpoint(weights)
    card = _model_card(weights, model, meta)
    return (
        Detector.from_model(model, ground="fixed", **kw),
        Detector.from_model(model, ground="auto", **kw),
        card,
    )


def _model_card(path: Path, model: Any, meta: dict[str, Any]) -> dict[str, Any]:
    """The report's model card: the architecture and what the checkpoint's meta tells."""
    cfg = model.config
    train = meta.get("train_config") or {}
    card: dict[str, Any] = {
        "file": str(path),
        "size_mb": round(path.stat().st_size / 1e6, 1),
        "preset": meta.get("preset", train.get("preset", "-")),
        "backbone": cfg.backbone,
        "parameters": sum(p.numel() for p in model.parameters()),
        "grid": f"{cfg.geometry.rows} x {cfg.geometry.cols} -> "
        f"{cfg.output_geometry.rows} x {cfg.output_geometry.cols}",
    }
    keys: tuple[str, ...] = ("dataset", "train_samples", "val_samples", "epochs", "epoch")
    keys += ("best_epoch", "val_loss", "wall_time_min", "test_set")
    card.update({k: meta[k] for k in keys if meta.get(k) is not None})
    if "epochs" not in card and "epochs" in train:
        card["epochs"] = train["epochs"]
    for k, v in (meta.get("test_metrics") or {}).items():
        card[f"card test {k}"] = v
    if (path.parent / "README.md").is_file():
        card["card file"] = str(path.parent / "README.md")
    return card


class _Split(list[Any]):
    """A list of samples with the label maps' geometry (what evaluate_split reads)."""

    def __init__(self, samples: list[Any], geometry: Any) -> None:
        super().__init__(samples)
        self.geometry = geometry


def _table1(detector: Any, cfg: DemoConfig, progress: bool) -> tuple[Any, float, float]:
    """Step 3: generate the test split in-process and evaluate; (result, gen s, eval s)."""
    from tqdm import tqdm

    from coopmap.evaluate import evaluate_split
    from coopmap.sim.generate import load_generator_config, make_sample

    gen = load_generator_config()
    t0 = time.perf_counter()
    samples = [
        make_sample(gen, cfg.test_seed, "test", i, nthreads=cfg.threads).to_sample()
        for i in tqdm(
            range(cfg.samples), desc="generate test split", unit="scan", disable=not progress
        )
    ]
    t1 = time.perf_counter()
    info = {"split": f"test, seed {cfg.test_seed}, generated in-process"}
    result = evaluate_split(_Split(samples, gen.geometry), detector, progress=progress, info=info)
    return result, t1 - t0, time.perf_counter() - t1


def _scenario(
    detector: Any, cfg: DemoConfig, use_ros: bool, out: Path, progress: bool
) -> tuple[Any, DemoSource, Path | None]:
    """Step 4: the scenario through the message path and the map builder, recorded: the
    world, the source, the run (its builder and cycle policy), the observers (GIF, bag)."""
    from coopmap.mapping import load_mapping_config
    from coopmap.scenario import GifSink, RunObserver, load_scenario, run_scenario

    world = load_scenario(cfg.scenario)
    snap = cfg.snapshot_time if cfg.snapshot_time is not None else cfg.duration / 2
    observers: list[RunObserver] = [GifSink()] if cfg.gif else []
    bag_path = out / BAG_NAME if use_ros else None
    bag, sink = None, None
    if bag_path is not None:
        from coopmap.ros.bag import BagWriter
        from coopmap.ros.bag_sink import BagSink

        bag = BagWriter(bag_path, storage="mcap", overwrite=True)
        sink = BagSink(bag, world, cfg.map_every, cfg.points_every)
        observers.append(sink)
    source = DemoSource(detector, use_ros, sink, snap)
    try:
        result = run_scenario(
            world, source, out / "scenario", mapping_config=load_mapping_config(),
            duration=cfg.duration, progress=progress, observers=observers,
        )  # fmt: skip
    finally:
        if bag is not None:
            bag.close()
    return result, source, bag_path


def _real_scan(detector: Any, path: Path) -> tuple[Any, dict[str, Any]]:
    """Step 5: the real XT-32 scan through the floor-estimating detector."""
    from coopmap.classes import CLASS_NAMES
    from coopmap.io import read_points

    points = read_points(path)
    det = detector(points)
    counts: dict[str, int] = {}
    for c in det.boxes.cls:
        counts[CLASS_NAMES[int(c)]] = counts.get(CLASS_NAMES[int(c)], 0) + 1
    summary = {
        "file": str(path),
        "points": len(points),
        "detections": len(det.boxes),
        "per_class": counts,
        "ms": 1e3 * sum(det.timings.values()),
    }
    return det, summary


# --------------------------------------------------------------------------- pictures
def _detector_picture(
    bev: np.ndarray,
    boxes: Boxes,
    class_map: np.ndarray,
    geometry: Any,
    truth: Boxes | None,
    titles: tuple[str, str],
    scale: int = 2,
) -> np.ndarray:
    """BEV with boxes (white: ground truth) beside the segmentation, display orientation.

    The BEV is drawn ``scale`` times its grid with every point ``scale`` pixels wide
    (a grey dilation), so that single LiDAR returns stay visible when the page shrinks it.
    """
    from scipy.ndimage import grey_dilation

    from coopmap.viz import bev_to_rgb, blend, draw_boxes, hstack_images, seg_to_rgb, to_display

    rgb = np.repeat(np.repeat(bev_to_rgb(bev), scale, axis=0), scale, axis=1)
    rgb = grey_dilation(rgb, size=(scale, scale, 1))
    img = rgb
    if truth is not None and len(truth):
        img = draw_boxes(img, truth, geometry, color=(235, 235, 235), width=scale, labels=False)
    img = draw_boxes(img, boxes, geometry, width=scale + 1)
    k = img.shape[0] // class_map.shape[0]
    seg = np.repeat(np.repeat(seg_to_rgb(class_map), k, axis=0), k, axis=1)
    seg = blend(seg, rgb, 0.3)
    seg = draw_boxes(seg, boxes, geometry, width=scale, labels=False)
    return hstack_images([to_display(img), to_display(seg)], pad=8, titles=list(titles))


def _pictures(
    out: Path, source: DemoSource, real_det: Any, real_geometry: Any, scenario_out: Path
) -> dict[str, Path]:
    """Step 6a: per-robot frames, the real scan, copies of the maps and the GIF."""
    from coopmap.viz import save_png

    files: dict[str, Path] = {}
    geo = source.detector.geometry
    for robot, s in sorted(source.snapshots.items()):
        img = _detector_picture(
            s.bev,
            s.boxes,
            s.class_map,
            geo,
            s.truth,
            (f"{robot}, t = {s.stamp:.1f} s: BEV + boxes", "segmentation"),
        )
        files[f"frame_{robot}.png"] = save_png(out / f"frame_{robot}.png", img)
    img = _detector_picture(
        real_det.bev,
        real_det.boxes,
        real_det.class_map,
        real_geometry,
        None,
        ("Hesai XT-32 (real): BEV + boxes", "segmentation"),
    )
    files["real_xt32.png"] = save_png(out / "real_xt32.png", img)
    for name in (
        "map_instance.png",
        "map_semantic.png",
        "map_occupancy.png",
        "map_semantic_gt.png",
        "errors.png",
        "run.gif",
    ):
        if (scenario_out / name).is_file():
            files[name] = Path(shutil.copy(scenario_out / name, out / name))
    return files


def _write_instances(path: Path, builder: Any) -> Path:
    """The final instance table as CSV (one row per instance)."""
    rows = builder.table()
    with path.open("w", newline="") as fh:
        if rows:
            writer = csv.DictWriter(fh, fieldnames=list(rows[0]))
            writer.writeheader()
            writer.writerows(rows)
    return path


def _stages(source: DemoSource, scenario: Any) -> dict[str, float]:
    """Table 4: mean seconds per scan of each stage (aggregation: per builder cycle)."""

    def mean(key: str) -> float:
        vals = [t[key] for t in source.timings if key in t]
        return float(np.mean(vals)) if vals else math.nan

    step = scenario.metrics["timings"].get("builder_step", {})
    return {
        "pointcloud2_to_array": mean("pointcloud2_to_array"),
        "filtering": mean("filter"),
        "bev": mean("bev"),
        "prediction": mean("network") + mean("decode"),
        "aggregation": step.get("mean_ms", math.nan) / 1e3,
    }


def _versions() -> dict[str, str]:
    from coopmap import __version__
    from coopmap.ros import ros_available

    out = {"coopmap": __version__, "python": platform.python_version()}
    for pkg in ("numpy", "torch", "onnxruntime", "open3d", "rosbags", "motmetrics"):
        out[pkg] = "-"
        for dist in (pkg, f"{pkg}-cpu"):
            try:
                out[pkg] = importlib.metadata.version(dist)
                break
            except importlib.metadata.PackageNotFoundError:
                continue
    out["rclpy"] = "yes" if ros_available() else "not installed"
    out["machine"] = f"{platform.machine()}, {_cpus()} CPU cores"
    return out


def _cpus() -> int:
    import os

    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


# --------------------------------------------------------------------------- run_demo
def run_demo(
    out_dir: str | Path = "demo_out",
    config: DemoConfig | None = None,
    weights: str | Path | None = None,
    ros: bool | None = None,
    progress: bool = True,
    say: Say | None = None,
) -> DemoResult:
    """Run the whole system on the demo scenario and write the report into ``out_dir``.

    Args:
        out_dir: output folder (created; files of an earlier demo are replaced).
        config: what to run (default: :func:`load_demo_config`).
        weights: checkpoint (``.pt``) or ``.onnx``; None = the shipped
            ``models/coopmap_fast.pt``.
        ros: True: the ROS 2 message path (error without the wheels); False: the core
            in-process; None: the message path when the wheels are installed.
        progress: tqdm bars.
        say: called with one line per step (e.g. ``rich.Console.print``).

    Returns:
        The :class:`DemoResult`; ``out_dir`` holds ``report.md``, ``report.html``, the
        three map images (+ the ground truth's), ``instances.csv``, ``frame_<robot>.png``,
        ``real_xt32.png``, ``run.gif``, ``demo_bag/`` (rosbag2 MCAP, with ROS), and the
        raw outputs in ``scenario/`` and ``evaluation/``.

    Raises:
        ModelError: the model file is missing or invalid.
        DatasetError: the real scan is missing.
        CoopmapError: ``ros=True`` without the ROS 2 wheels.
    """
    cfg = config or load_demo_config()
    say = say or (lambda _text: None)
    out = Path(out_dir)
    weights_path, real_path, use_ros, notes = _check(weights, ros, cfg)  # 1. check
    out.mkdir(parents=True, exist_ok=True)
    for n in notes:
        say(f"[yellow]note:[/] {n}")
    laps = _Laps()
    with tempfile.TemporaryDirectory(prefix="coopmap_demo_") as tmp:
        say(f"1/5 loading the model {weights_path} ({cfg.backend})")
        sim_det, real_det, card = _load_detectors(weights_path, cfg, Path(tmp))  # 2. load
        laps.lap("load model")
        say(f"2/5 Table 1: {cfg.samples} fresh synthetic test scans")
        evaluation, t_gen, t_eval = _table1(sim_det, cfg, progress)  # 3. Table 1
        evaluation.write(out / "evaluation")
        laps.add("generate test split", t_gen)
        laps.add("evaluate (Table 1)", t_eval)
        path_name = "the ROS 2 message path" if use_ros else "the in-process core"
        say(f"3/5 Table 3: scenario {cfg.scenario}, {cfg.duration:g} s, cnn through {path_name}")
        sim_det.keep_bev = True
        scenario, source, bag = _scenario(sim_det, cfg, use_ros, out, progress)  # 4. Table 3
        laps.lap("scenario (Table 3)")
        say("4/5 the real XT-32 scan")
        real, real_summary = _real_scan(real_det, real_path)  # 5. real scan
        laps.lap("real scan")
    say("5/5 pictures and report")
    files = _pictures(out, source, real, real_det.geometry, out / "scenario")  # 6. report
    files["instances.csv"] = _write_instances(out / "instances.csv", scenario.builder)
    if bag is not None:
        files[BAG_NAME] = bag
    result = DemoResult(
        out, files, cfg, weights_path, use_ros, notes, evaluation, scenario,
        _stages(source, scenario), laps.steps, real_summary,
    )  # fmt: skip
    laps.lap("pictures and report")
    _write_report(result, card)
    return result


class _Laps:
    """Wall seconds of the demo's steps, in order."""

    def __init__(self) -> None:
        self.steps: dict[str, float] = {}
        self._t = time.perf_counter()

    def lap(self, name: str) -> None:
        """The time since the last lap (or ``add``) is step ``name``."""
        now = time.perf_counter()
        self.steps[name] = now - self._t
        self._t = now

    def add(self, name: str, seconds: float) -> None:
        """Step ``name`` took ``seconds`` (measured elsewhere); the next lap starts now."""
        self.steps[name] = seconds
        self._t = time.perf_counter()


def _write_report(result: DemoResult, card: dict[str, Any]) -> None:
    """``report.md`` and ``report.html`` (:mod:`coopmap.report.demo`) into the folder."""
    from coopmap.report.demo import build_report

    report = build_report(result, card, _versions())
    out, files = result.out_dir, result.files
    files["report.md"] = out / "report.md"
    files["report.md"].write_text(report.to_markdown())
    files["report.html"] = out / "report.html"
    files["report.html"].write_text(report.to_html(out))


def summary_rows(result: DemoResult) -> Sequence[tuple[str, str, str]]:
    """(figure, ours, paper's) rows of the short summary the CLI prints."""
    from coopmap.report.demo import summary_figures

    return summary_figures(result)
