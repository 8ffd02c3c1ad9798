"""The static map of the hall: a ROS map_server occupancy map (pgm + yaml).

The grid follows ``nav_msgs/OccupancyGrid``: ``occupancy[row, col]`` with the row along
the map's y and the column along its x; ``origin`` is the map-frame pose (x, y, yaw) of
the corner of cell (0, 0); values are -1 unknown, 0 free, 100 occupied. The pgm image
is stored top row first (the largest y), as map_server reads and map_saver writes it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from coopmap.errors import MappingError

__all__ = ["FREE", "OCCUPIED", "UNKNOWN", "StaticMap"]

UNKNOWN, FREE, OCCUPIED = -1, 0, 100
"""The three OccupancyGrid values of a trinary map."""

# map_saver's shades (trinary): occupied black, free white, unknown grey.
_PGM_OCCUPIED, _PGM_FREE, _PGM_UNKNOWN = 0, 254, 205
_MODES = ("trinary", "scale", "raw")


@dataclass(eq=False)
class StaticMap:
    """An occupancy map in the map frame.

    Attributes:
        occupancy: (rows, cols) int8, -1 / 0 / 100 (``raw`` / ``scale`` maps may hold
            0..100), row along map y, column along map x.
        resolution: metres per cell.
        origin: (x, y, yaw) of cell (0, 0)'s outer corner in the map frame, m / rad.
    """

    occupancy: np.ndarray
    resolution: float = 10 / 152
    origin: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        occ = np.asarray(self.occupancy)
        if occ.ndim != 2 or occ.size == 0:
            raise MappingError(
                f"static map occupancy must be a non-empty 2-D array, got shape {occ.shape}"
            )
        bad = (occ != UNKNOWN) & ((occ < 0) | (occ > OCCUPIED))
        if bad.any():
            raise MappingError(
                f"static map occupancy must be -1 or 0..100, got {np.unique(occ[bad])[:5].tolist()}"
            )
        self.occupancy = occ.astype(np.int8)
        if not (math.isfinite(self.resolution) and self.resolution > 0):
            raise MappingError(f"static map resolution must be > 0 m, got {self.resolution!r}")
        if len(self.origin) == 2:
            self.origin = (float(self.origin[0]), float(self.origin[1]), 0.0)
        if len(self.origin) != 3 or not all(math.isfinite(v) for v in self.origin):
            raise MappingError(f"static map origin must be (x, y, yaw), got {self.origin!r}")
        self.origin = tuple(float(v) for v in self.origin)  # type: ignore[assignment]

    # construction ---------------------------------------------------------------------
    @classmethod
    def empty(
        cls,
        size_x: float,
        size_y: float,
        resolution: float = 10 / 152,
        origin: tuple[float, float] | tuple[float, float, float] = (0.0, 0.0),
        fill: int = FREE,
    ) -> StaticMap:
        """A map of ``size_x`` x ``size_y`` m, every cell ``fill`` (free by default)."""
        if size_x <= 0 or size_y <= 0:
            raise MappingError(f"static map size must be > 0 m, got {size_x!r} x {size_y!r}")
        cols, rows = round(size_x / resolution), round(size_y / resolution)
        return cls(np.full((max(rows, 1), max(cols, 1)), fill, np.int8), resolution, tuple(origin))  # type: ignore[arg-type]

    @classmethod
    def from_yaml(cls, path: str | Path) -> StaticMap:
        """Read a map_server map: the yaml (image, resolution, origin, negate,
        occupied_thresh, free_thresh, mode) and the image it names (pgm, png...)."""
        from PIL import Image

        p = Path(path)
        try:
            meta: Any = yaml.safe_load(p.read_text())
        except OSError as err:
            raise MappingError(f"cannot read map yaml {p}: {err.strerror}") from None
        except yaml.YAMLError as err:
            raise MappingError(f"{p} is not valid YAML: {err}") from None
        if not isinstance(meta, dict):
            raise MappingError(f"{p}: a map yaml must be a mapping, got {type(meta).__name__}")
        for key in ("image", "resolution", "origin"):
            if key not in meta:
                raise MappingError(f"{p}: map yaml lacks {key!r}")
        mode = str(meta.get("mode", "trinary"))
        if mode not in _MODES:
            raise MappingError(f"{p}: map mode {mode!r} is not one of {', '.join(_MODES)}")
        origin = meta["origin"]
        if not isinstance(origin, list | tuple) or len(origin) != 3:
            raise MappingError(f"{p}: origin must be [x, y, yaw], got {origin!r}")
        image_path = Path(meta["image"])
        if not image_path.is_absolute():
            image_path = p.parent / image_path
        try:
            with Image.open(image_path) as im:
                shade = np.asarray(im.convert("L"), dtype=np.float64)
        except OSError as err:
            raise MappingError(f"cannot read map image {image_path}: {err}") from None
        occ_thresh = float(meta.get("occupied_thresh", 0.65))
        free_thresh = float(meta.get("free_thresh", 0.196))
        negate = bool(int(meta.get("negate", 0)))
        # map_server: occ = (255 - shade) / 255 unless negated; top image row = largest y.
        if mode == "raw":
            occupancy = np.where(shade > 100, UNKNOWN, shade)
        else:
            occ = shade / 255.0 if negate else (255.0 - shade) / 255.0
            occupancy = np.full(shade.shape, UNKNOWN, np.float64)
            occupancy[occ > occ_thresh] = OCCUPIED
            occupancy[occ < free_thresh] = FREE
            if mode == "scale":
                mid = (occ >= free_thresh) & (occ <= occ_thresh)
                occupancy[mid] = np.rint(99 * (occ[mid] - free_thresh) / (occ_thresh - free_thresh))
        return cls(
            np.flipud(occupancy).astype(np.int8),
            float(meta["resolution"]),
            (float(origin[0]), float(origin[1]), float(origin[2])),
        )

    def save(self, yaml_path: str | Path) -> None:
        """Write ``<name>.yaml`` and ``<name>.pgm`` (trinary, as map_saver does)."""
        from PIL import Image

        p = Path(yaml_path)
        p.parent.mkdir(parents=True, exist_ok=True)
        pgm = p.with_suffix(".pgm")
        shade = np.full(self.occupancy.shape, _PGM_UNKNOWN, np.uint8)
        shade[self.occupancy == FREE] = _PGM_FREE
        shade[self.occupancy >= 65] = _PGM_OCCUPIED
        shade[(self.occupancy > FREE) & (self.occupancy < 65)] = _PGM_UNKNOWN
        Image.fromarray(np.flipud(shade)).save(pgm)
        meta = {
            "image": pgm.name,
            "mode": "trinary",
            "resolution": float(self.resolution),
            "origin": [float(v) for v in self.origin],
            "negate": 0,
            "occupied_thresh": 0.65,
            "free_thresh": 0.196,
        }
        p.write_text(yaml.safe_dump(meta, sort_keys=False))

    # geometry -------------------------------------------------------------------------
    @property
    def shape(self) -> tuple[int, int]:
        """(rows, cols): rows along map y, columns along map x."""
        return (self.occupancy.shape[0], self.occupancy.shape[1])

    @property
    def size(self) -> tuple[float, float]:
        """(size_x, size_y) in metres."""
        return (self.shape[1] * self.resolution, self.shape[0] * self.resolution)

    def world_to_cell(self, xy: np.ndarray) -> np.ndarray:
        """(..., 2) map-frame metres (x, y) -> (..., 2) float64 continuous (row, col).

        Cell (r, c) spans [r, r + 1) x [c, c + 1); ``np.floor`` gives its index.
        """
        xy = np.asarray(xy, dtype=np.float64)
        ox, oy, oyaw = self.origin
        dx, dy = xy[..., 0] - ox, xy[..., 1] - oy
        c, s = math.cos(oyaw), math.sin(oyaw)
        out = np.empty_like(xy)
        out[..., 0] = (-s * dx + c * dy) / self.resolution
        out[..., 1] = (c * dx + s * dy) / self.resolution
        return out

    def cell_to_world(self, rc: np.ndarray) -> np.ndarray:
        """(..., 2) continuous (row, col) -> (..., 2) float64 map-frame metres (x, y)."""
        rc = np.asarray(rc, dtype=np.float64)
        ox, oy, oyaw = self.origin
        lx, ly = rc[..., 1] * self.resolution, rc[..., 0] * self.resolution
        c, s = math.cos(oyaw), math.sin(oyaw)
        out = np.empty_like(rc)
        out[..., 0] = ox + c * lx - s * ly
        out[..., 1] = oy + s * lx + c * ly
        return out

    def cell_centres(self) -> np.ndarray:
        """(rows, cols, 2) float64 map-frame (x, y) of every cell centre, m."""
        r, c = np.meshgrid(
            np.arange(self.shape[0]) + 0.5, np.arange(self.shape[1]) + 0.5, indexing="ij"
        )
        return self.cell_to_world(np.stack([r, c], axis=-1))
