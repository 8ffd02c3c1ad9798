"""The per-scan detection step: point cloud -> BEV -> network -> boxes + class map.

Used by ``coopmap detect``, the scenario's ``cnn`` detection source and the ROS
detector node. One call of :class:`Detector` does, timing each step:

1. filter: drop non-finite points, scale 0..255 intensities to [0, 1], optionally move the z window to the cloud's
   ground (lowest point) as the paper's detection node does, crop to the BEV region;
2. bev: encode the points on the model's grid (:func:`coopmap.bev.encode`);
3. network: run the CNN (PyTorch or onnxruntime);
4. decode: peaks, top-K, score threshold -> boxes in the sensor frame, argmax class map.
"""

from __future__ import annotations

import copy
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np

from coopmap.bev.geometry import BEVGeometry
from coopmap.boxes import Boxes
from coopmap.errors import ModelError, PointCloudError

__all__ = ["Detection", "Detector"]


@dataclass
class Detection:
    """The result of one scan.

    Attributes:
        boxes: detections in the sensor frame (metres, radians), by descending score.
        class_map: (h, w) uint8 seg values (0 background, class id + 1) on
            ``output_geometry`` (152 x 152 for paper, 80 x 80 for fast).
        output_geometry: the grid of ``class_map`` (sensor frame).
        bev: the (3, H, W) float32 network input, kept for pictures (or None).
        timings: seconds per step: "filter", "bev", "network", "decode".
    """

    boxes: Boxes
    class_map: np.ndarray
    output_geometry: BEVGeometry
    bev: np.ndarray | None
    timings: dict[str, float] = field(default_factory=dict)


class Detector:
    """Detect objects in single scans with a trained :class:`~coopmap.model.CoopNet`.

    Args:
        weights: a coopmap checkpoint (``.pt``) or an exported ``.onnx`` file (which
            always runs on onnxruntime); None = :func:`~coopmap.model.default_weights_path`.
        device: torch device for the ``torch`` backend.
        score_threshold: boxes with a lower score are dropped (paper: 0.3).
        ground_relative: take the cloud's lowest point as the ground (z window
            [ground, ground + z_range]) instead of the fixed sensor-frame window.
        backend: "torch" or "onnx" (onnxruntime, CPU); a ``.pt`` file is exported to a
            temporary ONNX file for the onnx backend.
        threads: CPU threads for the network (sets torch's global thread count for the
            torch backend); None leaves the default.
        keep_bev: keep the BEV input in each :class:`Detection`.

    Raises:
        ModelError: the weights file is missing or invalid, or the backend is unknown.
    """

    def __init__(
        self,
        weights: str | Path | None = None,
        device: str = "cpu",
        score_threshold: float = 0.3,
        ground_relative: bool = False,
        backend: Literal["torch", "onnx"] = "torch",
        threads: int | None = None,
        keep_bev: bool = True,
        _model: Any = None,
    ) -> None:
        import torch

        from coopmap.model import default_weights_path, export_onnx, load_checkpoint

        if backend not in ("torch", "onnx"):
            raise ModelError(f"backend must be 'torch' or 'onnx', got {backend!r}")
        self.score_threshold = float(score_threshold)
        self.ground_relative = ground_relative
        self.backend = backend
        self.device = device
        self.keep_bev = keep_bev
        if threads is not None and backend == "torch":
            torch.set_num_threads(threads)
        path = Path(weights) if weights is not None else default_weights_path()
        if _model is None and not path.is_file():
            raise ModelError(
                f"weights file {path} does not exist"
                + (" (the shipped model; train one or pass --weights)" if weights is None else "")
            )
        self._torch_model = None
        self._onnx = None
        if _model is None and path.suffix == ".onnx":  # an exported file runs on onnxruntime
            self.backend = backend = "onnx"
            from coopmap.model import OnnxModel

            self._onnx = OnnxModel(path, threads=threads or 2)
            if self._onnx.config is None:
                raise ModelError(
                    f"{path} has no coopmap config metadata; export it with `coopmap export`"
                )
            self.config = self._onnx.config
            return
        model = _model if _model is not None else load_checkpoint(path, map_location=device)[0]
        self.config = model.config
        if backend == "torch":
            self._torch_model = model.to(device).eval()
        else:
            from coopmap.model import OnnxModel

            self._tmp = tempfile.TemporaryDirectory(prefix="coopmap_onnx_")
            onnx_path = export_onnx(
                copy.deepcopy(model).cpu().eval(), Path(self._tmp.name) / "model.onnx"
            )
            self._onnx = OnnxModel(onnx_path, threads=threads or 2)

    @classmethod
    def from_model(cls, model: Any, **kw: Any) -> Detector:
        """A detector around an in-memory model (tests, training-time evaluation)."""
        return cls(weights=None, _model=model, **kw)

    @property
    def geometry(self) -> BEVGeometry:
        """The network's input grid (sensor frame)."""
        return self.config.geometry

    @property
    def output_geometry(self) -> BEVGeometry:
        """The grid of the outputs and of :attr:`Detection.class_map`."""
        return self.config.output_geometry

    def __call__(self, points: np.ndarray) -> Detection:
        """Detect in one scan: ``points`` (N, >= 3) ``[x, y, z, (intensity)]``, sensor frame, m."""
        import torch

        from coopmap.bev import encode, ground_level
        from coopmap.model import decode

        timings: dict[str, float] = {}
        t0 = time.perf_counter()
        pts = _as_cloud(points)
        geo = self.geometry
        if self.ground_relative:
            ground = ground_level(pts, geo)
            if ground is not None:
                geo = geo.model_copy(update={"min_z": ground, "max_z": ground + geo.z_range})
        keep = (
            (pts[:, 0] >= geo.min_x)
            & (pts[:, 0] < geo.max_x)
            & (pts[:, 1] >= geo.min_y)
            & (pts[:, 1] < geo.max_y)
            & (pts[:, 2] >= geo.min_z)
            & (pts[:, 2] <= geo.max_z)
        )
        pts = pts[keep]
        t1 = time.perf_counter()
        bev = encode(pts, geo)
        t2 = time.perf_counter()
        if self._onnx is not None:
            outputs: dict[str, Any] = self._onnx(bev[None])
        else:
            assert self._torch_model is not None
            with torch.inference_mode():
                x = torch.from_numpy(bev[None]).to(self.device)
                outputs = self._torch_model(x)
        t3 = time.perf_counter()
        boxes, class_map = decode(
            outputs, self.output_geometry, score_threshold=self.score_threshold
        )[0]
        if self.ground_relative and geo.min_z != self.geometry.min_z:
            # the network saw z relative to the ground: shift box centres back to the sensor frame
            boxes = boxes.with_(
                params=boxes.params + np.array([0, 0, geo.min_z - self.geometry.min_z, 0, 0, 0, 0])
            )
        t4 = time.perf_counter()
        timings.update(filter=t1 - t0, bev=t2 - t1, network=t3 - t2, decode=t4 - t3)
        return Detection(
            boxes, class_map, self.output_geometry, bev if self.keep_bev else None, timings
        )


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
    # The simulator's intensities are reflectances in [0, 1]; drivers that report
    # 0..255 (Velodyne, Hesai) are brought to the same scale.
    if len(out) and out[:, 3].max() > 1.0:
        out[:, 3] = np.clip(out[:, 3] / 255.0, 0.0, 1.0)
    return out
