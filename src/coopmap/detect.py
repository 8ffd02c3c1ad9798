"""The per-scan detection step: point cloud -> floor -> levelled BEV -> network -> boxes.

Used by ``coopmap detect``, the scenario's ``cnn`` detection source and the ROS
detector node. One call of :class:`Detector` does, timing each step:

1. filter: drop non-finite points, bring 0..255 / 16-bit intensities to [0, 1];
2. floor: find the floor under the sensor (``ground``, see :class:`DetectorConfig`) and
   move the scan into the *levelled* frame (:func:`coopmap.ground.level_points`): the
   floor at the BEV's ``min_z`` (-0.5 m, where the simulator's training data have it),
   z up, x the sensor's x axis projected onto the floor; crop to the BEV region;
3. bev: encode the points on the model's grid (:func:`coopmap.bev.encode`);
4. network: run the CNN (PyTorch or onnxruntime);
5. decode: peaks, top-K, score threshold -> boxes in the levelled frame, argmax class map
   (small pieces removed), and the cells with returns above ``obstacle_height``.

Ground modes: ``auto`` fits the floor plane in every scan
(:func:`coopmap.ground.estimate_floor`) and falls back, with one logged warning, to the
``fixed`` pose when a scan shows no floor; ``fixed`` uses ``sensor_height`` / ``tilt``
(default the simulator's 0.5 m, level: the levelled frame is then the sensor frame);
``lowest`` is the paper's detection node: the cloud's lowest point is the floor.
"""

from __future__ import annotations

import copy
import logging
import math
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
from pydantic import Field

from coopmap.bev.geometry import BEVGeometry
from coopmap.boxes import Boxes
from coopmap.classes import OBSTACLE
from coopmap.config import StrictModel
from coopmap.errors import ConfigError, ModelError, PointCloudError
from coopmap.ground import (
    NOMINAL_FLOOR,
    FloorEstimate,
    FloorPose,
    FloorSmoother,
    estimate_floor,
    level_points,
)
from coopmap.io.intensity import normalize_intensity

__all__ = [
    "SCORE_THRESHOLD",
    "SEG_MIN_AREA",
    "Detection",
    "Detector",
    "DetectorConfig",
    "GroundMode",
]

_log = logging.getLogger(__name__)

SCORE_THRESHOLD: float = 0.3
"""The paper's confidence threshold: boxes with a lower score are dropped."""

SEG_MIN_AREA: float = 0.08
"""Smallest connected piece of one class, m^2, that
:func:`coopmap.model.decode.clean_class_map` keeps in the detector's class map: on the
``fast`` grid (0.125 m cells, 0.0156 m^2) pieces of up to 5 cells go; a trash bin's
footprint is 0.1-0.2 m^2. On 150 scans of the randomised validation split the eighth
retrain's head scored 0.406 mIoU (paper protocol) bare, 0.447 / 0.470 / 0.475 / 0.452
without the pieces under 3 / 5 / 6 / 8 cells."""
OBSTACLE_HEIGHT: float = 0.15
"""m: a return this high above the floor makes its output cell an obstacle
(:attr:`Detection.obstacles`): above the floor's noise and a tilt's error over 10 m,
below every movable class but the pallet jack's forks."""

GroundMode = Literal["auto", "fixed", "lowest"]
FloorSource = Literal["estimated", "smoothed", "fallback", "fixed", "lowest", "given"]


BACKENDS = ("torch", "onnx")
"""The network runtimes a :class:`Detector` runs on."""


def check_backend(backend: str, name: str = "backend") -> None:
    """Raise :class:`ModelError` naming ``name`` unless ``backend`` is one of :data:`BACKENDS`."""
    if backend not in BACKENDS:
        raise ModelError(f"{name} must be 'torch' or 'onnx', got {backend!r}")


class DetectorConfig(StrictModel):
    """How a :class:`Detector` runs (CLI options and ROS parameters map onto it)."""

    weights: Path | None = None
    """Checkpoint (``.pt``) or exported ``.onnx``; None = the shipped model."""
    backend: Literal["torch", "onnx"] = "torch"
    """``torch`` or ``onnx`` (onnxruntime, CPU; a ``.onnx`` file always runs on it)."""
    device: str = "cpu"
    """torch device of the ``torch`` backend."""
    score_threshold: float = Field(default=SCORE_THRESHOLD, ge=0.0, le=1.0)
    """Boxes with a score at or below it are dropped (paper: 0.3)."""
    ground: GroundMode = "auto"
    """``auto`` (fit the floor per scan, fall back to ``fixed``), ``fixed`` or ``lowest``."""
    sensor_height: float | None = Field(default=None, gt=0.0, le=20.0)
    """Sensor height above the floor, m, for ``fixed`` and the ``auto`` fallback;
    None = 0.5 m (the simulator's)."""
    tilt: tuple[float, float] | None = None
    """(roll, pitch) of the sensor over the floor, rad, for ``fixed`` and the fallback;
    None = level."""
    threads: int | None = Field(default=None, ge=1, le=256)
    """onnxruntime threads (None: 2). The torch backend uses torch's global setting, which
    the entry point (CLI, node) sets; the Detector never changes it."""
    onnx_spinning: bool = False
    """Let onnxruntime's threads busy-wait after each run (its default). Off: on a 2-core
    machine the spinning threads take the CPU from the decoding and the map builder."""
    floor_smoothing: float = Field(default=0.0, ge=0.0, lt=1.0)
    """``auto`` on a stream: weight of the past in the exponential smoothing of the floor
    (:class:`coopmap.ground.FloorSmoother`; 0 = every scan on its own). The ROS node
    uses 0.8."""
    floor_clearance: float = Field(default=0.0, ge=0.0, le=0.5)
    """Drop the points less than this above the floor (levelled z < min_z + clearance),
    m, before the BEV: the floor returns' share in the BEV then no longer depends on
    where within its noise the floor was put (0 = keep them, as the training data do)."""
    keep_bev: bool = True
    """Keep the BEV input in each :class:`Detection` (for pictures)."""
    seg_min_area: float = Field(default=SEG_MIN_AREA, ge=0.0, le=10.0)
    """m^2: connected pieces of one class smaller than this leave the class map
    (:func:`coopmap.model.decode.clean_class_map`; 0 keeps the head's argmax as it is)."""
    obstacle_height: float = Field(default=OBSTACLE_HEIGHT, ge=0.0, le=3.0)
    """m above the floor: output cells with a LiDAR return at least this high are
    :attr:`Detection.obstacles` (the published segmentation's
    :data:`~coopmap.classes.OBSTACLE` where the head says background)."""

    def fixed_floor(self) -> FloorPose:
        """The ``fixed`` pose: ``sensor_height`` (0.5 m) and ``tilt`` (level)."""
        roll, pitch = self.tilt if self.tilt is not None else (0.0, 0.0)
        height = self.sensor_height if self.sensor_height is not None else NOMINAL_FLOOR.height
        return FloorPose(height, roll, pitch)


@dataclass
class Detection:
    """The result of one scan.

    Attributes:
        boxes: detections in the *levelled* frame (x, y as the sensor's, projected onto the
            floor; z up with the floor at the BEV's ``min_z``, -0.5 m), metres and radians,
            by descending score. With ``ground="fixed"`` and the default pose this is the
            sensor frame.
        class_map: (h, w) uint8 seg values (0 background, class id + 1) on
            ``output_geometry`` (152 x 152 for paper, 80 x 80 for fast): the head's argmax
            without its pieces under ``seg_min_area`` (:func:`~coopmap.model.decode.clean_class_map`).
        output_geometry: the grid of ``class_map`` (levelled frame).
        bev: the (3, H, W) float32 network input, kept for pictures (or None).
        timings: seconds per step: "filter", "floor", "bev", "network", "decode".
        floor: the sensor's pose over the floor that levelled the scan.
        floor_source: where ``floor`` came from: "estimated" (this scan's fit), "smoothed"
            (the stream's), "fallback" (no floor found: the fixed pose), "fixed",
            "lowest" or "given" (passed to the call).
        floor_estimate: this scan's :class:`~coopmap.ground.FloorEstimate` (``auto``
            only, else None).
        class_map_argmax: the head's argmax before the small pieces left (or None).
        obstacles: (h, w) bool on ``output_geometry``: a LiDAR return at least
            ``obstacle_height`` above the floor in the cell (or None).
    """

    boxes: Boxes
    class_map: np.ndarray
    output_geometry: BEVGeometry
    bev: np.ndarray | None
    timings: dict[str, float] = field(default_factory=dict)
    floor: FloorPose = NOMINAL_FLOOR
    floor_source: FloorSource = "fixed"
    floor_estimate: FloorEstimate | None = None
    class_map_argmax: np.ndarray | None = None
    obstacles: np.ndarray | None = None

    @property
    def segmentation(self) -> np.ndarray:
        """(h, w) uint8 the class map as published (``/<robot>/segmentation``, a
        :class:`~coopmap.mapping.instances.RobotFrame`'s ``class_map``): ``class_map``
        with :data:`~coopmap.classes.OBSTACLE` where it is background and ``obstacles``
        shows returns; ``class_map`` itself without ``obstacles``."""
        if self.obstacles is None:
            return self.class_map
        out = self.class_map.copy()
        out[(out == 0) & self.obstacles] = OBSTACLE
        return out

    def floor_report(self) -> dict[str, Any]:
        """JSON-ready floor facts: source, height (m), roll/pitch (deg) and the estimate."""
        out: dict[str, Any] = {
            "source": self.floor_source,
            "height": round(self.floor.height, 4),
            "roll_deg": round(math.degrees(self.floor.roll), 3),
            "pitch_deg": round(math.degrees(self.floor.pitch), 3),
        }
        if self.floor_estimate is not None:
            out["estimate"] = self.floor_estimate.as_dict()
        return out


class Detector:
    """Detect objects in single scans with a trained :class:`~coopmap.model.CoopNet`.

    Args:
        weights: a coopmap checkpoint (``.pt``) or an exported ``.onnx`` file (which
            always runs on onnxruntime); None = :func:`~coopmap.model.default_weights_path`.
        device, score_threshold, ground, sensor_height, tilt, backend, threads,
        keep_bev, floor_smoothing, floor_clearance, seg_min_area, obstacle_height: see
            :class:`DetectorConfig` (None: its default).
        config: a whole :class:`DetectorConfig` instead (the other options must then be
            left at their defaults).
        ground_relative: the former switch: True = ``ground="lowest"``, False =
            ``ground="fixed"``.

    Raises:
        ModelError: the weights file is missing or invalid, or the backend is unknown.
        ConfigError: an option is out of range.
    """

    def __init__(
        self,
        weights: str | Path | None = None,
        device: str = "cpu",
        score_threshold: float = SCORE_THRESHOLD,
        ground: GroundMode = "auto",
        sensor_height: float | None = None,
        tilt: tuple[float, float] | None = None,
        backend: Literal["torch", "onnx"] = "torch",
        threads: int | None = None,
        keep_bev: bool = True,
        floor_smoothing: float = 0.0,
        floor_clearance: float | None = None,
        seg_min_area: float = SEG_MIN_AREA,
        obstacle_height: float = OBSTACLE_HEIGHT,
        *,
        config: DetectorConfig | None = None,
        ground_relative: bool | None = None,
        _model: Any = None,
    ) -> None:
        check_backend(backend)
        if ground_relative is not None:
            ground = "lowest" if ground_relative else "fixed"
        if config is None:
            config = _options_config(
                weights=Path(weights) if weights is not None else None,
                backend=backend,
                device=device,
                score_threshold=score_threshold,
                ground=ground,
                sensor_height=sensor_height,
                tilt=tilt,
                threads=threads,
                floor_smoothing=floor_smoothing,
                keep_bev=keep_bev,
                seg_min_area=seg_min_area,
                obstacle_height=obstacle_height,
                **({} if floor_clearance is None else {"floor_clearance": floor_clearance}),
            )
        self.cfg = config
        self.score_threshold = config.score_threshold
        self.ground: GroundMode = config.ground
        self.backend = config.backend
        self.device = config.device
        self.keep_bev = config.keep_bev
        self.smoother = (
            FloorSmoother(config.floor_smoothing) if config.floor_smoothing > 0 else None
        )
        self.fallbacks = 0
        """Scans of ``auto`` that found no floor and used the fixed pose."""
        self._torch_model: Any = None
        self._onnx: Any = None
        if _model is not None:
            self._use_model(_model)
            return
        path = _weights_file(config)
        if path.suffix == ".onnx":  # an exported file runs on onnxruntime
            self._use_onnx_file(path)
        else:
            from coopmap.model import load_checkpoint

            self._use_model(load_checkpoint(path, map_location=self.device)[0])

    def _use_onnx_file(self, path: Path) -> None:
        """Run the exported network ``path`` on onnxruntime (whatever ``backend`` says).

        Raises:
            ModelError: the file carries no coopmap config metadata.
        """
        from coopmap.model import OnnxModel

        self.backend = "onnx"
        self._onnx = OnnxModel(path, threads=self.cfg.threads or 2, spinning=self.cfg.onnx_spinning)
        if self._onnx.config is None:
            raise ModelError(
                f"{path} has no coopmap config metadata; export it with `coopmap export`"
            )
        self.config = self._onnx.config

    def _use_model(self, model: Any) -> None:
        """Run the in-memory :class:`~coopmap.model.CoopNet` ``model``: on ``device`` with
        torch, or exported to a temporary ONNX file for onnxruntime."""
        self.config = model.config
        if self.backend == "torch":
            self._torch_model = model.to(self.device).eval()
            return
        from coopmap.model import OnnxModel, export_onnx

        self._tmp = tempfile.TemporaryDirectory(prefix="coopmap_onnx_")
        onnx_path = export_onnx(
            copy.deepcopy(model).cpu().eval(), Path(self._tmp.name) / "model.onnx"
        )
        self._onnx = OnnxModel(
            onnx_path, threads=self.cfg.threads or 2, spinning=self.cfg.onnx_spinning
        )

    @classmethod
    def from_model(cls, model: Any, **kw: Any) -> Detector:
        """A detector around an in-memory model (tests, training-time evaluation)."""
        return cls(weights=None, _model=model, **kw)

    @property
    def geometry(self) -> BEVGeometry:
        """The network's input grid (levelled frame)."""
        return self.config.geometry

    @property
    def output_geometry(self) -> BEVGeometry:
        """The grid of the outputs and of :attr:`Detection.class_map`."""
        return self.config.output_geometry

    def reset(self) -> None:
        """Forget the stream's smoothed floor (a new bag, a remounted sensor)."""
        if self.smoother is not None:
            self.smoother.reset()

    def find_floor(self, points: np.ndarray) -> tuple[FloorPose, FloorSource, FloorEstimate | None]:
        """The floor pose this detector levels ``points`` with (see :class:`DetectorConfig`).

        Args:
            points: (N, >= 3) finite float32, sensor frame, m.

        Returns:
            (pose, source, this scan's estimate or None).
        """
        if self.ground == "fixed":
            return self.cfg.fixed_floor(), "fixed", None
        if self.ground == "lowest":
            from coopmap.bev import ground_level

            low = ground_level(points, self.geometry)
            if low is None:
                return self.cfg.fixed_floor(), "fixed", None
            return FloorPose(-low), "lowest", None
        est = estimate_floor(points)
        if self.smoother is not None:
            pose = self.smoother.update(est)
            if pose is not None:
                return pose, ("estimated" if est.ok and pose == est.pose() else "smoothed"), est
        elif est.ok:
            return est.pose(), "estimated", est
        self.fallbacks += 1
        if self.fallbacks == 1:
            fixed = self.cfg.fixed_floor()
            _log.warning(
                "no floor found in a scan (%s): using the fixed floor %.2f m below the "
                "sensor for it and any later such scan",
                est.reason,
                fixed.height,
            )
        return self.cfg.fixed_floor(), "fallback", est

    def __call__(self, points: np.ndarray, floor: FloorPose | None = None) -> Detection:
        """Detect in one scan.

        Args:
            points: (N, >= 3) ``[x, y, z, (intensity)]``, sensor frame, m.
            floor: the sensor's pose over the floor, if known (e.g. a dataset's calib
                file); None = the ``ground`` mode decides.

        Returns:
            The :class:`Detection`, boxes in the levelled frame.
        """
        import torch

        from coopmap.bev import encode, obstacle_mask
        from coopmap.model.decode import clean_class_map, decode

        timings: dict[str, float] = {}
        t0 = time.perf_counter()
        pts = _as_cloud(points)
        t1 = time.perf_counter()
        estimate: FloorEstimate | None = None
        if floor is not None:
            source: FloorSource = "given"
        else:
            floor, source, estimate = self.find_floor(pts)
        geo = self.geometry
        pts = level_points(pts, floor, floor_z=geo.min_z)
        keep = (
            (pts[:, 0] >= geo.min_x)
            & (pts[:, 0] < geo.max_x)
            & (pts[:, 1] >= geo.min_y)
            & (pts[:, 1] < geo.max_y)
            & (pts[:, 2] >= geo.min_z + self.cfg.floor_clearance)
            & (pts[:, 2] <= geo.max_z)
        )
        pts = pts[keep]
        t2 = time.perf_counter()
        bev = encode(pts, geo)
        t3 = time.perf_counter()
        if self._onnx is not None:
            outputs: dict[str, Any] = self._onnx(bev[None])
        else:
            assert self._torch_model is not None
            with torch.inference_mode():
                x = torch.from_numpy(bev[None]).to(self.device)
                outputs = self._torch_model(x)
        t4 = time.perf_counter()
        (boxes, argmax), *_ = decode(
            outputs, self.output_geometry, score_threshold=self.score_threshold
        )
        class_map = clean_class_map(argmax, self.output_geometry, self.cfg.seg_min_area)
        obstacles = obstacle_mask(bev, geo, class_map.shape, self.cfg.obstacle_height)
        t5 = time.perf_counter()
        timings.update(filter=t1 - t0, floor=t2 - t1, bev=t3 - t2, network=t4 - t3, decode=t5 - t4)
        return Detection(
            boxes,
            class_map,
            self.output_geometry,
            bev if self.keep_bev else None,
            timings,
            floor,
            source,
            estimate,
            argmax,
            obstacles,
        )


def _options_config(**options: Any) -> DetectorConfig:
    """The :class:`DetectorConfig` of :class:`Detector`'s keyword options.

    Raises:
        ConfigError: an option is out of range (names the first bad option and value).
    """
    from pydantic import ValidationError

    try:
        return DetectorConfig(**options)
    except ValidationError as err:
        first = err.errors(include_url=False)[0]
        loc = ".".join(str(p) for p in first["loc"])
        raise ConfigError(
            f"detector option {loc}: {first['msg']} (got {str(first.get('input'))[:80]})"
        ) from None


def _weights_file(config: DetectorConfig) -> Path:
    """The weights file of ``config`` (None: the shipped model), checked to be readable.

    Raises:
        ModelError: the file is missing (or a folder, a FIFO, a dangling link, ...).
    """
    from coopmap.errors import file_problem
    from coopmap.model import default_weights_path

    path = config.weights if config.weights is not None else default_weights_path()
    if (problem := file_problem(path)) is not None:
        shipped = " (the shipped model; train one or pass --weights)"
        raise ModelError(
            f"weights file {path} {problem}{shipped if config.weights is None else ''}"
        )
    return path


def _as_cloud(points: np.ndarray) -> np.ndarray:
    """(N, >= 3) finite float32 ``[x, y, z, intensity]`` (intensity 0 if absent)."""
    arr = np.asarray(points)
    if arr.ndim != 2 or arr.shape[1] < 3 or arr.dtype.kind not in "iuf":
        raise PointCloudError(
            f"points must be an (N, >= 3) numeric array, got {arr.dtype} {arr.shape}"
        )
    out = np.zeros((len(arr), 4), np.float32)
    out[:, : min(4, arr.shape[1])] = arr[:, :4]
    out = out[np.isfinite(out).all(axis=1)]
    # The simulator's intensities are reflectances in [0, 1]; arrays straight from a
    # driver (0..255 Velodyne / Hesai / Livox, 16-bit Ouster) are brought to the same scale
    # (the readers in coopmap.io have done it already: then this changes nothing).
    if len(out) and out[:, 3].max() > 1.0:
        out[:, 3] = normalize_intensity(out[:, 3], "auto")
    return out
