"""The typed container for oriented 3D boxes, and their footprints.

A box is (class, score, x, y, z, w, l, h, yaw) in a named frame: (x, y, z) is the box
centre in metres, ``l`` its extent along the heading, ``w`` across it, ``h`` its height,
``yaw`` the heading in radians counter-clockwise from the frame's x axis (REP-103).

A box's footprint is its rotated ``l`` x ``w`` rectangle in the (x, y) plane. It is
defined here once: as corners (:meth:`Boxes.corners_bev`), as a shapely polygon
(:func:`footprint_polygon`) and as grid cells (:func:`footprint_windows`,
:func:`rasterize_footprints`: a cell belongs to a box when its centre lies inside).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from coopmap.classes import NUM_CLASSES
from coopmap.errors import InputError
from coopmap.geometry import Pose2D, wrap_angle

if TYPE_CHECKING:
    from shapely import Polygon

    from coopmap.bev.geometry import BEVGeometry

__all__ = ["Boxes", "footprint_polygon", "footprint_windows", "rasterize_footprints"]

_COLS = ("x", "y", "z", "w", "l", "h", "yaw")


@dataclass(eq=False)
class Boxes:
    """N oriented boxes.

    Attributes:
        cls: (N,) int64 class ids 0..13.
        params: (N, 7) float64 ``[x, y, z, w, l, h, yaw]``, metres / radians.
        score: (N,) float32 confidence in [0, 1] (1 for ground truth).
        ids: (N,) int64 instance ids (-1 where unknown).
        frame: name of the frame the boxes are expressed in (e.g. "sensor", "map").
        yaw_conf: (N,) float32 in [0, 1], how sure the detector is of the direction
            along the box's axis (which way it faces), apart from the axis itself: the
            length of the network's (sin, cos) output; 1 for ground truth and for
            sources that do not report it.
    """

    cls: np.ndarray
    params: np.ndarray
    score: np.ndarray = field(default=None)  # type: ignore[arg-type]  # None -> ones
    ids: np.ndarray = field(default=None)  # type: ignore[arg-type]  # None -> -1
    frame: str = "sensor"
    yaw_conf: np.ndarray = field(default=None)  # type: ignore[arg-type]  # None -> ones

    def __post_init__(self) -> None:
        self.params = np.asarray(self.params, dtype=np.float64).reshape(-1, 7)
        n = len(self.params)
        self.cls = np.asarray(self.cls, dtype=np.int64).reshape(-1)
        self.score = (
            np.ones(n, np.float32)
            if self.score is None
            else np.asarray(self.score, dtype=np.float32).reshape(-1)
        )
        self.ids = (
            np.full(n, -1, np.int64)
            if self.ids is None
            else np.asarray(self.ids, dtype=np.int64).reshape(-1)
        )
        self.yaw_conf = (
            np.ones(n, np.float32)
            if self.yaw_conf is None
            else np.asarray(self.yaw_conf, dtype=np.float32).reshape(-1)
        )
        for name in ("cls", "score", "ids", "yaw_conf"):
            if len(getattr(self, name)) != n:
                raise InputError(
                    f"Boxes.{name} has {len(getattr(self, name))} entries, params has {n}"
                )
        if n and (self.cls.min() < 0 or self.cls.max() >= NUM_CLASSES):
            raise InputError(
                f"Boxes.cls must lie in 0..{NUM_CLASSES - 1}, got {sorted(set(self.cls.tolist()))}"
            )
        if not np.isfinite(self.params).all():
            bad = np.flatnonzero(~np.isfinite(self.params).all(axis=1))
            raise InputError(f"Boxes.params has non-finite values in rows {bad.tolist()}")
        if n and not ((self.yaw_conf >= 0) & (self.yaw_conf <= 1)).all():
            bad = np.flatnonzero(~((self.yaw_conf >= 0) & (self.yaw_conf <= 1)))
            raise InputError(
                f"Boxes.yaw_conf must lie in [0, 1], got {self.yaw_conf[bad].tolist()} "
                f"in rows {bad.tolist()}"
            )

    # construction ---------------------------------------------------------------------
    @classmethod
    def empty(cls, frame: str = "sensor") -> Boxes:
        return cls(np.zeros(0, np.int64), np.zeros((0, 7)), frame=frame)

    @classmethod
    def from_rows(
        cls, rows: Iterable[Sequence[float]], frame: str = "sensor", with_score: bool = False
    ) -> Boxes:
        """From rows ``class x y z w l h yaw [score]`` (the label / detection line format)."""
        arr = np.asarray(list(rows), dtype=np.float64).reshape(-1, 9 if with_score else 8)
        return cls(
            arr[:, 0].round().astype(np.int64),
            arr[:, 1:8],
            arr[:, 8] if with_score else None,  # type: ignore[arg-type]
            frame=frame,
        )

    @classmethod
    def concat(cls, items: Sequence[Boxes]) -> Boxes:
        if not items:
            return cls.empty()
        frames = {b.frame for b in items}
        if len(frames) > 1:
            raise InputError(f"cannot concatenate boxes in different frames: {sorted(frames)}")
        return cls(
            np.concatenate([b.cls for b in items]),
            np.concatenate([b.params for b in items]),
            np.concatenate([b.score for b in items]),
            np.concatenate([b.ids for b in items]),
            frame=items[0].frame,
            yaw_conf=np.concatenate([b.yaw_conf for b in items]),
        )

    # access ---------------------------------------------------------------------------
    def __len__(self) -> int:
        return len(self.params)

    def __getitem__(self, idx: int | slice | np.ndarray | Sequence[int]) -> Boxes:
        if isinstance(idx, int | np.integer):
            idx = [int(idx)]
        return Boxes(
            self.cls[idx],
            self.params[idx],
            self.score[idx],
            self.ids[idx],
            frame=self.frame,
            yaw_conf=self.yaw_conf[idx],
        )

    def __repr__(self) -> str:
        return f"Boxes(n={len(self)}, frame={self.frame!r})"

    x = property(lambda self: self.params[:, 0], doc="(N,) centre x, m")
    y = property(lambda self: self.params[:, 1], doc="(N,) centre y, m")
    z = property(lambda self: self.params[:, 2], doc="(N,) centre z, m")
    w = property(lambda self: self.params[:, 3], doc="(N,) width across the heading, m")
    l = property(lambda self: self.params[:, 4], doc="(N,) length along the heading, m")  # noqa: E741
    h = property(lambda self: self.params[:, 5], doc="(N,) height, m")
    yaw = property(lambda self: self.params[:, 6], doc="(N,) heading, rad")

    @property
    def xy(self) -> np.ndarray:
        """(N, 2) centres, m."""
        return self.params[:, :2]

    def to_rows(self, with_score: bool = False) -> np.ndarray:
        """(N, 8) ``class x y z w l h yaw`` or (N, 9) with score appended."""
        cols = [self.cls[:, None].astype(np.float64), self.params]
        if with_score:
            cols.append(self.score[:, None].astype(np.float64))
        return np.concatenate(cols, axis=1)

    def with_(self, **changes: object) -> Boxes:
        """A copy with some attributes replaced (``params``, ``score``, ``frame`` ...)."""
        kw = {
            "cls": self.cls,
            "params": self.params,
            "score": self.score,
            "ids": self.ids,
            "frame": self.frame,
            "yaw_conf": self.yaw_conf,
        }
        kw.update(changes)
        return Boxes(**kw)  # type: ignore[arg-type]

    # geometry -------------------------------------------------------------------------
    def corners_bev(self) -> np.ndarray:
        """(N, 4, 2) float64 footprint corners (x, y), counter-clockwise, starting front-left.

        Front-left = +l/2 along the heading, +w/2 to the left.
        """
        half_l, half_w = self.l / 2, self.w / 2
        local = np.stack(
            [
                np.stack([half_l, half_w], -1),
                np.stack([-half_l, half_w], -1),
                np.stack([-half_l, -half_w], -1),
                np.stack([half_l, -half_w], -1),
            ],
            axis=1,
        )  # [N, 4, 2]
        c, s = np.cos(self.yaw)[:, None], np.sin(self.yaw)[:, None]
        out = np.empty_like(local)
        out[..., 0] = c * local[..., 0] - s * local[..., 1] + self.x[:, None]
        out[..., 1] = s * local[..., 0] + c * local[..., 1] + self.y[:, None]
        return out

    def corners_3d(self) -> np.ndarray:
        """(N, 8, 3) float64 corners: the 4 footprint corners at the bottom, then at the top."""
        bev = self.corners_bev()
        zb = (self.z - self.h / 2)[:, None, None]
        zt = (self.z + self.h / 2)[:, None, None]
        bottom = np.concatenate([bev, np.broadcast_to(zb, (len(self), 4, 1))], axis=2)
        top = np.concatenate([bev, np.broadcast_to(zt, (len(self), 4, 1))], axis=2)
        return np.concatenate([bottom, top], axis=1)

    def contains_points(self, points: np.ndarray, margin: float = 0.0) -> np.ndarray:
        """(N, P) bool: point p lies inside box n enlarged by ``margin`` m on every side.

        ``points`` is (P, >=3) in the same frame as the boxes.
        """
        pts = np.asarray(points, dtype=np.float64)[:, :3]
        dx = pts[None, :, 0] - self.x[:, None]
        dy = pts[None, :, 1] - self.y[:, None]
        c, s = np.cos(self.yaw)[:, None], np.sin(self.yaw)[:, None]
        u = c * dx + s * dy
        v = -s * dx + c * dy
        dz = pts[None, :, 2] - self.z[:, None]
        inside: np.ndarray = (
            (np.abs(u) <= self.l[:, None] / 2 + margin)
            & (np.abs(v) <= self.w[:, None] / 2 + margin)
            & (np.abs(dz) <= self.h[:, None] / 2 + margin)
        )
        return inside

    def transform(self, pose: Pose2D, frame: str) -> Boxes:
        """Boxes expressed in the parent frame of ``pose`` (pose = child frame in parent).

        z, dimensions, class, score, ids and yaw_conf are unchanged; yaw is wrapped to [-pi, pi).
        """
        params = self.params.copy()
        params[:, :2] = pose.apply(self.params[:, :2])
        params[:, 6] = wrap_angle(self.params[:, 6] + pose.yaw)
        return self.with_(params=params, frame=frame)

    # BEV pixels -----------------------------------------------------------------------
    def to_pixels(self, geometry: BEVGeometry) -> np.ndarray:
        """(N, 5) float64 ``[row, col, w_px, l_px, yaw]`` on ``geometry``'s grid.

        row/col are continuous (cell (r, c) spans [r, r+1) x [c, c+1)); w is measured in
        columns and l in rows, which is exact when res_x == res_y. Yaw is unchanged since
        the row axis is +x and the column axis is +y.
        """
        uv = geometry.metres_to_pixels(self.xy)
        return np.stack(
            [uv[:, 0], uv[:, 1], self.w / geometry.res_y, self.l / geometry.res_x, self.yaw], axis=1
        )

    @classmethod
    def from_pixels(
        cls,
        cls_ids: np.ndarray,
        pixels: np.ndarray,
        geometry: BEVGeometry,
        z: np.ndarray | None = None,
        h: np.ndarray | None = None,
        score: np.ndarray | None = None,
        frame: str = "sensor",
    ) -> Boxes:
        """Inverse of :meth:`to_pixels`: ``pixels`` (N, 5) ``[row, col, w_px, l_px, yaw]``."""
        pixels = np.asarray(pixels, dtype=np.float64).reshape(-1, 5)
        n = len(pixels)
        xy = geometry.pixels_to_metres(pixels[:, :2])
        params = np.stack(
            [
                xy[:, 0],
                xy[:, 1],
                np.zeros(n) if z is None else np.asarray(z, np.float64),
                pixels[:, 2] * geometry.res_y,
                pixels[:, 3] * geometry.res_x,
                np.zeros(n) if h is None else np.asarray(h, np.float64),
                pixels[:, 4],
            ],
            axis=1,
        )
        return cls(cls_ids, params, score, frame=frame)  # type: ignore[arg-type]


# ------------------------------------------------------------------------------ footprints
def footprint_polygon(dims: tuple[float, float, float], pose: Pose2D, grow: float = 0.0) -> Polygon:
    """The footprint of one box of size ``dims`` = (w, l, h) m at ``pose`` (its centre
    and heading), each side pushed out by ``grow`` m, as a shapely polygon in the pose's
    parent frame; corners counter-clockwise from front-left, as :meth:`Boxes.corners_bev`."""
    from shapely import Polygon

    hl, hw = dims[1] / 2 + grow, dims[0] / 2 + grow
    c, s = math.cos(pose.yaw), math.sin(pose.yaw)
    corners = [(hl, hw), (-hl, hw), (-hl, -hw), (hl, -hw)]
    return Polygon([(pose.x + c * u - s * v, pose.y + s * u + c * v) for u, v in corners])


def footprint_windows(
    boxes: Boxes, geometry: BEVGeometry, order: Iterable[int] | None = None
) -> Iterator[tuple[int, slice, slice, np.ndarray]]:
    """The grid cells of each box's footprint, one window of the grid per box.

    Args:
        boxes: N boxes in the grid's frame.
        geometry: the grid (cell centres from :meth:`BEVGeometry.cell_centres`).
        order: the box indices to visit, in this order (default 0..N-1).

    Yields:
        ``(k, rows, cols, inside)`` for every box ``k`` that reaches the grid: the
        window ``grid[rows, cols]`` around it and the (len(rows), len(cols)) bool mask of
        the window's cells whose centre lies in the footprint (edges included).
    """
    xs, ys = geometry.cell_centres()
    for k in range(len(boxes)) if order is None else order:
        x, y, w, l, yaw = boxes.x[k], boxes.y[k], boxes.w[k], boxes.l[k], boxes.yaw[k]  # noqa: E741
        reach = np.hypot(w, l) / 2
        r = np.flatnonzero(np.abs(xs - x) <= reach)
        c = np.flatnonzero(np.abs(ys - y) <= reach)
        if not len(r) or not len(c):
            continue
        rows, cols = slice(int(r[0]), int(r[-1]) + 1), slice(int(c[0]), int(c[-1]) + 1)
        dx = xs[rows][:, None] - x
        dy = ys[cols][None, :] - y
        cos, sin = np.cos(yaw), np.sin(yaw)
        inside = (np.abs(cos * dx + sin * dy) <= l / 2) & (np.abs(-sin * dx + cos * dy) <= w / 2)
        yield int(k), rows, cols, inside


def rasterize_footprints(boxes: Boxes, geometry: BEVGeometry) -> np.ndarray:
    """(rows, cols) uint8 class map: cells whose centre lies in a box's footprint get
    its class id + 1 (later boxes over earlier ones); ``boxes`` in the grid's frame."""
    out = np.zeros(geometry.shape, np.uint8)
    for k, rows, cols, inside in footprint_windows(boxes, geometry):
        out[rows, cols][inside] = boxes.cls[k] + 1
    return out
