"""The dataset on disk: one directory per split, one file per sample and modality.

coopmap layout (written by ``coopmap generate``), per split directory ``DIR/<split>``::

    meta.json                 generator version, configuration, seeds, BEV geometry, counts
    lidar/NNNNNN.bin          (N, 4) float32 [x, y, z, intensity], sensor frame, full 360 deg
    label/NNNNNN.txt          one line per object: class_id x y z w l h yaw (m, rad, sensor)
    seg_labels/NNNNNN.png     (H, W) uint8 class id + 1, 0 background
    instances/NNNNNN.png      (H, W) uint16 instance id, 0 none
    calib/NNNNNN.txt          optional: ``height roll pitch`` of the sensor over the floor
                              (m, rad; :class:`coopmap.ground.FloorPose`)

Without a calib file the sensor is the paper's: 0.5 m above a level floor, and the
sensor frame is the levelled frame. With one, ``lidar`` holds the raw (tilted, lifted)
sensor-frame scan and the labels are in the levelled frame (floor at the BEV's
``min_z``, see :mod:`coopmap.ground`): level the points with
:func:`coopmap.ground.level_points` before encoding them.

The k-th label line (1-based) is the object whose pixels carry instance id k.

The authors' published layout (Coop-SLAM ``synth_depot_dataset``) has no ``meta.json``;
its label lines are ``cls x y z d1 d2 h yaw`` with d1 (extent across the heading, our
``w``) and d2 (extent along it, our ``l``) in BEV pixels of 10/608 m, and it has no
instance maps. ``layout="auto"`` picks ``"coopmap"`` when ``meta.json`` exists and
``"authors"`` otherwise; pass the layout explicitly to skip the detection.
"""

from __future__ import annotations

import collections.abc
import json
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from PIL import Image

from coopmap.bev.geometry import BEVGeometry
from coopmap.boxes import Boxes
from coopmap.config import read_text_file
from coopmap.errors import DatasetError
from coopmap.ground import FloorPose

__all__ = [
    "LAYOUTS",
    "DatasetSplit",
    "Sample",
    "atomic_write_bytes",
    "format_label_lines",
    "read_calib_file",
    "read_label_file",
    "sample_paths",
    "write_sample",
]

LAYOUTS = ("auto", "coopmap", "authors")
AUTHORS_PIXEL_SIZE = 10.0 / 608.0
"""Metres per BEV pixel of the authors' label dimensions d1, d2."""
MAX_LABEL_BYTES = 16 << 20
"""Largest label file read, bytes (a scan's labels are a few kB)."""

# subdirectory names per modality; the authors' layout accepts a few spellings
_DIRS = {
    "lidar": "lidar",
    "label": "label",
    "seg": "seg_labels",
    "instances": "instances",
    "calib": "calib",
}
_AUTHORS_DIRS = {
    "lidar": ("lidar", "velodyne", "lidar_bin"),
    "label": ("label", "labels", "annotations", "label_2"),
    "seg": ("seg_labels", "seg", "segmentation"),
}


@dataclass
class Sample:
    """One annotated scan.

    Attributes:
        name: file stem, e.g. "000123".
        points: (N, 4) float32 ``[x, y, z, intensity]``, sensor frame, m.
        boxes: ground-truth boxes in the sensor frame, score 1, ids = instance ids.
        seg: (H, W) uint8 class id + 1 (0 background) on the split's BEV geometry.
        instances: (H, W) uint16 instance id (0 none).
        floor: the sensor's pose over the floor when the scan is tilted or not at the
            nominal height (then ``points`` are raw sensor-frame points and ``boxes``
            are in the levelled frame); None = nominal, sensor frame = levelled frame.
    """

    name: str
    points: np.ndarray
    boxes: Boxes
    seg: np.ndarray | None = None
    instances: np.ndarray | None = None
    floor: FloorPose | None = None


def sample_paths(split_dir: Path, name: str) -> dict[str, Path]:
    """The files of sample ``name`` in a coopmap split directory, by modality."""
    split_dir = Path(split_dir)
    return {
        "lidar": split_dir / _DIRS["lidar"] / f"{name}.bin",
        "label": split_dir / _DIRS["label"] / f"{name}.txt",
        "seg": split_dir / _DIRS["seg"] / f"{name}.png",
        "instances": split_dir / _DIRS["instances"] / f"{name}.png",
        "calib": split_dir / _DIRS["calib"] / f"{name}.txt",
    }


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` via a temporary file in the same directory and a rename."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _png_bytes(image: np.ndarray) -> bytes:
    """Deterministic PNG encoding of a (H, W) uint8 or uint16 array."""
    import io

    buf = io.BytesIO()
    Image.fromarray(image).save(buf, format="PNG", compress_level=1)
    return buf.getvalue()


def format_label_lines(boxes: Boxes) -> str:
    """``class_id x y z w l h yaw`` lines (6 decimals), one per box, newline-terminated."""
    rows = [
        f"{int(c)} " + " ".join(f"{v:.6f}" for v in p)
        for c, p in zip(boxes.cls, boxes.params, strict=True)
    ]
    return "".join(r + "\n" for r in rows)


def write_sample(split_dir: Path, name: str, sample: Sample) -> None:
    """Write one sample into the coopmap layout under ``split_dir`` (atomically per file).

    The label file is written last, so a sample whose four files all exist is complete.
    """
    split_dir = Path(split_dir)
    paths = sample_paths(split_dir, name)
    pts = np.ascontiguousarray(sample.points, dtype=np.float32)
    if pts.ndim != 2 or pts.shape[1] != 4:
        raise DatasetError(f"sample {name}: points must be (N, 4), got shape {pts.shape}")
    atomic_write_bytes(paths["lidar"], pts.tobytes())
    if sample.seg is not None:
        atomic_write_bytes(
            paths["seg"], _png_bytes(np.ascontiguousarray(sample.seg, dtype=np.uint8))
        )
    if sample.instances is not None:
        inst = np.ascontiguousarray(sample.instances, dtype=np.uint16)
        atomic_write_bytes(paths["instances"], _png_bytes(inst))
    if sample.floor is not None:
        fl = sample.floor
        atomic_write_bytes(
            paths["calib"], f"{fl.height:.6f} {fl.roll:.8f} {fl.pitch:.8f}\n".encode()
        )
    atomic_write_bytes(paths["label"], format_label_lines(sample.boxes).encode())


def read_label_file(
    path: Path, layout: str = "coopmap", pixel_size: float = AUTHORS_PIXEL_SIZE
) -> Boxes:
    """Read a label file into sensor-frame :class:`Boxes` (ids 1..K in line order).

    ``layout="authors"`` converts the pixel dimensions d1, d2 to metres (w, l).
    """
    text = read_text_file(Path(path), MAX_LABEL_BYTES, "label file", DatasetError)
    rows: list[list[float]] = []
    for lineno, line in enumerate(text.splitlines(), 1):
        parts = line.split()
        if not parts or parts[0].startswith("#"):
            continue
        if len(parts) < 8:
            raise DatasetError(
                f"{path}:{lineno}: expected 8 values 'class x y z w l h yaw', got {line[:120]!r}"
            )
        try:
            rows.append([float(v) for v in parts[:8]])
        except ValueError:
            raise DatasetError(f"{path}:{lineno}: non-numeric value in {line[:120]!r}") from None
        if not (rows[-1][4] > 0 and rows[-1][5] > 0):  # also NaN
            raise DatasetError(
                f"{path}:{lineno}: box size w = {rows[-1][4]:g}, l = {rows[-1][5]:g} must be > 0"
            )
    arr = np.asarray(rows, dtype=np.float64).reshape(-1, 8)
    if layout == "authors":
        arr[:, 4:6] *= pixel_size  # d1 -> w, d2 -> l
    try:
        boxes = Boxes.from_rows(arr)
    except ValueError as err:
        raise DatasetError(f"{path}: {err}") from None
    return boxes.with_(ids=np.arange(1, len(boxes) + 1, dtype=np.int64))


def read_calib_file(path: Path) -> FloorPose:
    """Read ``height roll pitch`` (m, rad) of a calib file into a :class:`FloorPose`."""
    try:
        text = Path(path).read_text()
    except (OSError, UnicodeDecodeError) as err:
        raise DatasetError(f"cannot read calib file {path}: {err}") from None
    parts = text.split()
    try:
        h, roll, pitch = (float(v) for v in parts)
    except ValueError:
        raise DatasetError(
            f"{path}: expected 3 numbers 'height roll pitch', got {text[:200]!r}"
        ) from None
    if not (np.isfinite([h, roll, pitch]).all() and h > 0 and abs(roll) < 1.0 and abs(pitch) < 1.0):
        raise DatasetError(
            f"{path}: implausible sensor pose height {h} m, roll {roll} rad, pitch {pitch} rad"
        )
    return FloorPose(h, roll, pitch)


def _read_png(path: Path, dtype: type, shape: tuple[int, int]) -> np.ndarray:
    try:
        with Image.open(path) as im:
            arr = np.asarray(im)
    except OSError as err:
        raise DatasetError(f"cannot read image {path}: {err}") from None
    if arr.ndim == 3:  # an RGB(A) class map: take the first channel
        arr = arr[..., 0]
    if arr.shape != shape:
        raise DatasetError(f"{path}: image has shape {arr.shape}, the split's geometry is {shape}")
    return arr.astype(dtype, copy=False)


class DatasetSplit(collections.abc.Sequence[Sample]):
    """One split directory (e.g. ``DIR/train``) as a sequence of :class:`Sample`.

    Args:
        root: the split directory.
        layout: ``"auto"`` (default), ``"coopmap"`` or ``"authors"`` (see module docstring).

    Raises:
        DatasetError: the directory, its lidar or label folder, or meta.json is missing
            or malformed.
    """

    def __init__(self, root: str | Path, layout: str = "auto") -> None:
        self.root = Path(root)
        if layout not in LAYOUTS:
            raise DatasetError(f"unknown dataset layout {layout!r}; expected one of {LAYOUTS}")
        if not self.root.is_dir():
            raise DatasetError(f"dataset split directory {self.root} does not exist")
        meta_path = self.root / "meta.json"
        if layout == "auto":
            layout = "coopmap" if meta_path.is_file() else "authors"
        self.layout = layout
        self.meta: dict[str, Any] = {}
        if layout == "coopmap":
            try:
                self.meta = json.loads(meta_path.read_text())
            except OSError:
                raise DatasetError(f"{meta_path} is missing (coopmap layout)") from None
            except json.JSONDecodeError as err:
                raise DatasetError(f"{meta_path} is not valid JSON: {err}") from None
            self._dirs = {k: self.root / v for k, v in _DIRS.items()}
        else:
            self._dirs = {k: self._find_dir(k, names) for k, names in _AUTHORS_DIRS.items()}
            self._dirs["instances"] = self.root / _DIRS["instances"]
            self._dirs["calib"] = self.root / _DIRS["calib"]
        geo = self.meta.get("geometry")
        try:
            self.geometry = BEVGeometry(**geo) if geo else BEVGeometry()
        except (TypeError, ValueError) as err:
            raise DatasetError(f"{meta_path}: invalid geometry {geo!r}: {err}") from None
        for key in ("lidar", "label"):
            if not self._dirs[key].is_dir():
                raise DatasetError(f"{self.root}: no {key} directory ({self._dirs[key].name}/)")
        self._names = sorted(p.stem for p in self._dirs["label"].glob("*.txt"))
        self.unlabelled = sorted(
            {p.stem for p in self._dirs["lidar"].glob("*.bin")} - set(self._names)
        )
        """Scans in the lidar folder without a label file: not samples of the split
        (``coopmap evaluate`` reports them as skipped)."""
        pixel = self.meta.get("authors_pixel_size", AUTHORS_PIXEL_SIZE)
        self._pixel_size = float(pixel)

    def _find_dir(self, key: str, names: tuple[str, ...]) -> Path:
        for n in names:
            if (self.root / n).is_dir():
                return self.root / n
        return self.root / names[0]

    def names(self) -> list[str]:
        """Sample names (file stems) in sorted order."""
        return list(self._names)

    def check(self, limit: int | None = None) -> None:
        """Read every label file and check every point-cloud file's size (the first
        ``limit`` samples), so a bad sample stops a run before it starts, not mid-epoch.

        Raises:
            DatasetError: naming the first bad sample and how many there are.
        """
        bad: list[str] = []
        for name in self._names[:limit]:
            lidar = self._dirs["lidar"] / f"{name}.bin"
            try:
                size = lidar.stat().st_size
                if size % 16:
                    raise DatasetError(f"{lidar}: {size} bytes is not whole (x, y, z, i) points")
                read_label_file(self._dirs["label"] / f"{name}.txt", self.layout, self._pixel_size)
            except OSError as err:
                bad.append(f"cannot read point cloud {lidar}: {err.strerror}")
            except DatasetError as err:
                bad.append(str(err))
        if bad:
            raise DatasetError(
                f"{self.root}: {len(bad)} of {len(self._names[:limit])} samples are invalid; "
                f"first: {bad[0]}"
            )

    def __len__(self) -> int:
        return len(self._names)

    def __getitem__(self, i: int) -> Sample:  # type: ignore[override]
        if isinstance(i, slice):
            raise TypeError("DatasetSplit does not support slicing; index one sample at a time")
        n = len(self._names)
        if not -n <= int(i) < n:
            raise IndexError(f"sample index {i} out of range for {n} samples in {self.root}")
        name = self._names[int(i)]
        lidar = self._dirs["lidar"] / f"{name}.bin"
        try:
            raw = np.fromfile(lidar, dtype=np.float32)
        except OSError as err:
            raise DatasetError(f"cannot read point cloud {lidar}: {err.strerror}") from None
        if raw.size % 4:
            raise DatasetError(
                f"{lidar}: {raw.size} floats is not a multiple of 4 (x, y, z, intensity)"
            )
        boxes = read_label_file(self._dirs["label"] / f"{name}.txt", self.layout, self._pixel_size)
        seg_path = self._dirs["seg"] / f"{name}.png"
        inst_path = self._dirs["instances"] / f"{name}.png"
        shape = self.geometry.shape
        seg = _read_png(seg_path, np.uint8, shape) if seg_path.is_file() else None
        inst = _read_png(inst_path, np.uint16, shape) if inst_path.is_file() else None
        calib = self._dirs["calib"] / f"{name}.txt"
        floor = read_calib_file(calib) if calib.is_file() else None
        return Sample(name, raw.reshape(-1, 4), boxes, seg, inst, floor)
