"""Detection sources: what a robot sends the map builder for one scan.

Every source implements :class:`DetectionSource`: ``detect(scan) -> (boxes, class_map)``
with boxes in the robot's sensor frame and a uint8 class map (class id + 1, 0
background) on the source's :attr:`~DetectionSource.geometry`.

* :class:`OracleSource` (``oracle``): the ground truth of what the robot's LiDAR actually
  sees — the bodies with >= 15 occupied BEV cells in its region and their full
  footprints as its segmentation (computed by :meth:`coopmap.scenario.World.scan`) —
  degraded by configurable noise: Gaussian centre and yaw errors, misses, false
  positives, class confusions and 180-degree flips. It judges the map builder alone.
* :class:`CnnSource` (``cnn``): the trained network (:class:`coopmap.detect.Detector`)
  on the simulated scan.
"""

from __future__ import annotations

import math
import zlib
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

import numpy as np
from pydantic import Field, model_validator

from coopmap.bev.geometry import BEVGeometry
from coopmap.boxes import Boxes, rasterize_footprints
from coopmap.classes import CLASSES, NUM_CLASSES
from coopmap.config import StrictModel, load_config, preset_path
from coopmap.errors import ScenarioError
from coopmap.geometry import wrap_angle
from coopmap.scenario.world import OUTPUT_GEOMETRY, RobotScan

__all__ = [
    "SOURCES",
    "CnnSource",
    "DetectionSource",
    "OracleConfig",
    "OracleSource",
    "load_oracle_config",
    "make_source",
]


@runtime_checkable
class DetectionSource(Protocol):
    """Turns one robot's scan into detections and a segmentation."""

    name: str
    needs_segmentation: bool
    """The source reads :attr:`RobotScan.class_map` (the ground-truth footprints)."""

    @property
    def geometry(self) -> BEVGeometry:
        """The grid of the returned class maps (sensor frame)."""
        ...

    def detect(self, scan: RobotScan) -> tuple[Boxes, np.ndarray]:
        """(boxes in the sensor frame with class and score, (h, w) uint8 class map as
        published: 0..14, and :data:`~coopmap.classes.OBSTACLE` where a source knows of
        returns above the floor that it does not classify)."""
        ...


class OracleConfig(StrictModel):
    """Noise of the oracle source (preset ``configs/oracle/default.yaml``)."""

    sigma_xy: float = Field(default=0.05, ge=0)
    """Std of the centre error along x and y, m."""
    sigma_yaw: float = Field(default=0.05, ge=0)
    """Std of the yaw error, rad."""
    sigma_dims: float = Field(default=0.0, ge=0)
    """Std of the width and length errors, m."""
    miss_rate: float = Field(default=0.05, ge=0, le=1)
    """Probability that a visible body is not detected."""
    false_positive_rate: float = Field(default=0.02, ge=0, le=1)
    """False detections per true detection (at least one draw per frame)."""
    confusion_rate: float = Field(default=0.0, ge=0, le=1)
    """Probability that a detection gets another (random) class."""
    flip_rate: float = Field(default=0.0, ge=0, le=1)
    """Probability that a detection's yaw is turned by pi."""
    score_range: tuple[float, float] = (0.6, 1.0)
    """Scores of true detections, uniform."""
    false_positive_score_range: tuple[float, float] = (0.3, 0.6)
    seed: int = 0
    """Noise seed (combined with the robot name and the stamp: same input, same output)."""

    @model_validator(mode="after")
    def _ranges(self) -> OracleConfig:
        for name in ("score_range", "false_positive_score_range"):
            lo, hi = getattr(self, name)
            if not 0 <= lo <= hi <= 1:
                raise ValueError(f"{name} must satisfy 0 <= lo <= hi <= 1, got {(lo, hi)}")
        return self


def load_oracle_config(name_or_path: str | Path = "default") -> OracleConfig:
    """A preset name (``configs/oracle/<name>.yaml``) or a YAML file."""
    p = Path(name_or_path)
    if p.suffix in (".yaml", ".yml"):
        return load_config(OracleConfig, p)
    return load_config(OracleConfig, preset_path(str(name_or_path), "oracle"))


class OracleSource:
    """Ground truth of what the robot sees, with noise (see :class:`OracleConfig`).

    Per scan, from a generator seeded by (seed, robot, stamp):

    1. each visible body is missed with ``miss_rate``;
    2. the others get N(0, sigma_xy) on x and y, N(0, sigma_yaw) on yaw (and
       N(0, sigma_dims) on w, l), a flip by pi with ``flip_rate``, another class with
       ``confusion_rate``, and a score from ``score_range``;
    3. Binomial(max(n, 1), ``false_positive_rate``) false detections of random classes
       at nominal size, anywhere in the BEV region, are added and their rectangles
       painted into the class map where it is background;
    4. the class map is the visible bodies' full footprints (misses included: a
       network's segmentation head does not depend on its box head).
    """

    name = "oracle"
    needs_segmentation = True

    def __init__(self, config: OracleConfig | None = None) -> None:
        self.config = config or OracleConfig()

    @property
    def geometry(self) -> BEVGeometry:
        return OUTPUT_GEOMETRY

    def _rng(self, scan: RobotScan) -> np.random.Generator:
        return np.random.default_rng(
            [self.config.seed, zlib.crc32(scan.robot.encode()), round(scan.stamp * 1000)]
        )

    def detect(self, scan: RobotScan) -> tuple[Boxes, np.ndarray]:
        cfg, rng = self.config, self._rng(scan)
        truth = scan.visible
        n = len(truth)
        keep = rng.random(n) >= cfg.miss_rate
        det = truth[keep]
        k = len(det)
        params = det.params.copy()
        params[:, :2] += rng.normal(0.0, cfg.sigma_xy, (k, 2))
        params[:, 6] += rng.normal(0.0, cfg.sigma_yaw, k)
        params[:, 3:5] = np.maximum(params[:, 3:5] + rng.normal(0.0, cfg.sigma_dims, (k, 2)), 0.05)
        params[:, 6] += np.where(rng.random(k) < cfg.flip_rate, math.pi, 0.0)
        params[:, 6] = wrap_angle(params[:, 6])
        cls = det.cls.copy()
        confused = rng.random(k) < cfg.confusion_rate
        # another class, uniform: shift by 1..13 modulo 14
        cls[confused] = (cls[confused] + rng.integers(1, NUM_CLASSES, confused.sum())) % NUM_CLASSES
        score = rng.uniform(*cfg.score_range, k).astype(np.float32)
        boxes = Boxes(cls, params, score, det.ids, frame="sensor")

        if scan.class_map is None:
            raise ScenarioError(
                f"scan of {scan.robot!r} has no footprint class map; ask World.scan for it"
            )
        class_map = scan.class_map.copy()
        n_fp = int(rng.binomial(max(n, 1), cfg.false_positive_rate))
        if n_fp:
            fp = self._false_positives(rng, n_fp, scan.geometry)
            painted = rasterize_footprints(fp, scan.geometry)
            free = class_map == 0
            class_map[free] = painted[free]
            boxes = Boxes.concat([boxes, fp])
        return boxes, class_map

    def _false_positives(self, rng: np.random.Generator, n: int, geo: BEVGeometry) -> Boxes:
        cls = rng.integers(0, NUM_CLASSES, n)
        dims = np.array([CLASSES[c].dims for c in cls], dtype=np.float64).reshape(n, 3)
        x = rng.uniform(geo.min_x + 0.5, geo.max_x - 0.5, n)
        y = rng.uniform(geo.min_y + 0.5, geo.max_y - 0.5, n)
        yaw = rng.uniform(-math.pi, math.pi, n)
        params = np.column_stack(
            [x, y, dims[:, 2] / 2 - 0.5, dims[:, 0], dims[:, 1], dims[:, 2], yaw]
        )
        score = rng.uniform(*self.config.false_positive_score_range, n).astype(np.float32)
        return Boxes(cls, params, score, np.full(n, -1), frame="sensor")


class CnnSource:
    """The trained network on the simulated scans (:class:`coopmap.detect.Detector`).

    Args:
        weights: checkpoint or ONNX file (None: the shipped ``models/coopmap_fast.pt``).
        detector: a ready :class:`~coopmap.detect.Detector` instead of ``weights``.
        **detector_kw: passed to :class:`~coopmap.detect.Detector` (``score_threshold``,
            ``backend``, ``threads``, ``device``...).

    Raises:
        ModelError: the weights file is missing or invalid (from the Detector).
    """

    name = "cnn"
    needs_segmentation = False

    def __init__(
        self, weights: str | Path | None = None, detector: Any = None, **detector_kw: Any
    ) -> None:
        from coopmap.detect import Detector

        detector_kw.setdefault("keep_bev", False)
        detector_kw.setdefault("backend", "onnx")  # about 2x faster than torch on a CPU
        # the simulated robots' mount is known (the paper's 0.5 m, level): no estimate
        detector_kw.setdefault("ground", "fixed")
        self.detector = detector if detector is not None else Detector(weights, **detector_kw)
        self.timings: list[dict[str, float]] = []

    @property
    def geometry(self) -> BEVGeometry:
        return self.detector.output_geometry

    def detect(self, scan: RobotScan) -> tuple[Boxes, np.ndarray]:
        out = self.detector(scan.points)
        self.timings.append(out.timings)
        return out.boxes, out.segmentation  # with obstacle cells, as the ROS node publishes


SOURCES: dict[str, type] = {"oracle": OracleSource, "cnn": CnnSource}
"""Source name -> class; a plain dict, patchable in tests."""


def make_source(name: str, **kw: Any) -> DetectionSource:
    """Build the source ``name`` (``oracle``: ``config=OracleConfig``; ``cnn``:
    ``weights=...`` and Detector options)."""
    try:
        cls = SOURCES[name]
    except KeyError:
        raise ScenarioError(
            f"unknown detection source {name!r}; expected one of {', '.join(SOURCES)}"
        ) from None
    return cls(**kw)  # type: ignore[no-any-return]
