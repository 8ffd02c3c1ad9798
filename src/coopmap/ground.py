"""The floor under the sensor: its pose, and levelling a scan onto the training frame.

Frames (REP-103): the *sensor* frame is the LiDAR's own (possibly tilted by its mount);
the *floor* frame has its origin on the floor below the sensor, z up, and its x axis the
sensor's x axis projected onto the floor. The sensor's pose over the floor is
:class:`FloorPose` ``(height, roll, pitch)``::

    p_floor = R(roll, pitch) @ p_sensor + [0, 0, height],  R = Ry(pitch) @ Rx(roll)

(ROS roll-pitch-yaw with yaw 0). The *levelled* frame is the floor frame shifted so that
the floor sits at ``floor_z`` (the BEV's ``min_z``, -0.5 m for both presets: the paper's
LiDAR 0.5 m above the floor). Boxes and BEV images are always in the levelled frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from coopmap.errors import ConfigError

__all__ = [
    "LEVELLED_FLOOR_Z",
    "NOMINAL_FLOOR",
    "FloorEstimate",
    "FloorPose",
    "FloorSmoother",
    "estimate_floor",
    "level_points",
    "rotation",
]


@dataclass(frozen=True)
class FloorPose:
    """The sensor's pose over the floor.

    Attributes:
        height: sensor height above the floor, m (> 0).
        roll: rotation about the sensor's x axis, rad.
        pitch: rotation about the y axis, rad.
    """

    height: float
    roll: float = 0.0
    pitch: float = 0.0

    def rotation(self) -> np.ndarray:
        """(3, 3) float64 floor <- sensor rotation ``Ry(pitch) @ Rx(roll)``."""
        return rotation(self.roll, self.pitch)

    def matrix(self) -> np.ndarray:
        """(4, 4) float64 homogeneous floor <- sensor transform."""
        m = np.eye(4)
        m[:3, :3] = self.rotation()
        m[2, 3] = self.height
        return m


NOMINAL_FLOOR = FloorPose(0.5)
"""The paper's mount: 0.5 m above the floor, level."""

LEVELLED_FLOOR_Z = -NOMINAL_FLOOR.height
"""z of the floor in the levelled frame, m: where the paper's level 0.5 m mount sees it."""


def rotation(roll: float, pitch: float) -> np.ndarray:
    """(3, 3) float64 ``Ry(pitch) @ Rx(roll)`` (radians)."""
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    rx = np.array([[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]])
    ry = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])
    return ry @ rx


def level_points(
    points: np.ndarray, floor: FloorPose, floor_z: float = LEVELLED_FLOOR_Z
) -> np.ndarray:
    """Move a sensor-frame scan into the levelled frame (floor at ``floor_z``).

    Args:
        points: (N, C >= 3) float array, sensor frame, m; columns past 3 are kept.
        floor: the sensor's pose over the floor.
        floor_z: where the floor lands, m (the BEV's ``min_z``).

    Returns:
        (N, C) float32 copy; x, y, z in the levelled frame.
    """
    pts = np.asarray(points)
    out = np.array(pts, dtype=np.float32, copy=True)
    if floor.roll != 0.0 or floor.pitch != 0.0:
        r = floor.rotation().astype(np.float32)
        xyz = pts[:, :3].astype(np.float32, copy=False)
        for k in range(3):  # element-wise: no BLAS threads
            out[:, k] = r[k, 0] * xyz[:, 0] + r[k, 1] * xyz[:, 1] + r[k, 2] * xyz[:, 2]
    out[:, 2] += np.float32(floor.height + floor_z)
    return out


# ------------------------------------------------------------------------------------------
# estimating the floor from a scan
# ------------------------------------------------------------------------------------------
FloorMethod = Literal["plane", "support", "none"]


@dataclass(frozen=True)
class FloorEstimate:
    """The floor under the sensor, estimated from one scan (:func:`estimate_floor`).

    Attributes:
        height: sensor height above the floor, m (the floor plane's distance from the
            sensor origin); NaN when no floor was found.
        roll, pitch: the sensor's tilt over the floor, rad (as in :class:`FloorPose`).
        inlier_ratio: fraction of the candidate points (below the sensor, within the fit
            radius) within ``threshold`` of the floor, in [0, 1].
        ok: a floor was found and passed every check; False means "no floor found".
        inliers: number of points the final fit used.
        method: "plane" (RANSAC + least squares on floor returns), "support" (no floor
            returns: the common level the objects' lowest points stand on, tilt 0) or
            "none".
        reason: why ``ok`` is False, or why the plane fit gave way to "support".
    """

    height: float
    roll: float
    pitch: float
    inlier_ratio: float
    ok: bool
    inliers: int = 0
    method: FloorMethod = "plane"
    reason: str = ""

    def pose(self) -> FloorPose:
        """The estimate as a :class:`FloorPose` (meaningful only when ``ok``)."""
        return FloorPose(self.height, self.roll, self.pitch)

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready values: height m, roll/pitch degrees, inlier ratio, ok, method, reason."""
        return {
            "height": round(self.height, 4) if math.isfinite(self.height) else None,
            "roll_deg": round(math.degrees(self.roll), 3),
            "pitch_deg": round(math.degrees(self.pitch), 3),
            "inlier_ratio": round(self.inlier_ratio, 4),
            "inliers": self.inliers,
            "ok": self.ok,
            "method": self.method,
            "reason": self.reason,
        }


def _no_floor(reason: str, ratio: float = 0.0, inliers: int = 0) -> FloorEstimate:
    return FloorEstimate(math.nan, 0.0, 0.0, ratio, False, inliers, "none", reason)


def _plane_to_pose(normal: np.ndarray, height: float) -> tuple[float, float, float]:
    """(height, roll, pitch) of the floor plane ``normal . p + height = 0`` (unit normal, up).

    The floor's normal in the sensor frame is ``R^T e_z = (-sin p, sin r cos p, cos r cos p)``.
    """
    nx, ny, nz = (float(v) for v in normal)
    return float(height), math.atan2(ny, nz), -math.asin(max(-1.0, min(1.0, nx)))


@dataclass(frozen=True)
class _FitSettings:
    """The settings of :func:`estimate_floor` (see its arguments) that the plane fit uses."""

    max_radius: float
    min_height: float
    max_height: float
    max_tilt_deg: float
    threshold: float
    hypotheses: int
    sample_size: int
    min_inliers: int
    min_spread: float
    max_below: float
    seed: int
    fit_size: int = 8192


def estimate_floor(
    points: np.ndarray,
    *,
    max_radius: float = 12.0,
    min_radius: float = 0.4,
    min_height: float = 0.2,
    max_height: float = 3.0,
    max_tilt_deg: float = 10.0,
    threshold: float = 0.03,
    hypotheses: int = 64,
    sample_size: int = 768,
    min_inliers: int = 150,
    min_spread: float = 0.6,
    max_below: float = 0.1,
    support: bool = True,
    seed: int = 0,
) -> FloorEstimate:
    """Fit the floor under the sensor: its height and the sensor's roll and pitch.

    The method (vectorised NumPy, about 1-3 ms for a 64k-point scan on one core), one
    step a function:

    1. :func:`_floor_candidates`: points below the sensor within ``min_radius..max_radius``.
    2. :func:`_ransac_plane`: ``hypotheses`` planes through the lowest points of 1 m cells
       (from a ``sample_size`` subsample), scored by the floor area on them less the
       area under them.
    3. :func:`_refine_plane` (least squares) and :func:`_check_plane`: at least
       ``min_inliers`` inliers, spread at least ``min_spread`` m, at most ``max_below`` x
       the inliers under the plane, tilt and height within bounds.
    4. :func:`_support_estimate` (``support=True``, only when 2-3 fail: a floor that
       returns nothing, e.g. a black carpet): the common level the objects' lowest
       points stand on, level, ``method="support"``.

    Args:
        points: (N, >= 3) float array, sensor frame, m (columns past 3 are ignored).
        max_radius, min_radius: horizontal range of the candidate points, m.
        min_height, max_height: the floor lies this far below the sensor, m.
        max_tilt_deg: the largest sensor tilt, degrees.
        threshold: the inlier distance of the final fit, m (about 3 sigma of the range
            noise).
        hypotheses, sample_size: RANSAC planes, and the points they are drawn from.
        min_inliers, min_spread, max_below: the checks of step 3.
        support: fall back to the support level when no floor plane passes.
        seed: the sampler's seed; the result is a pure function of the points.

    Returns:
        A :class:`FloorEstimate`; ``ok`` False (with ``reason``) when no floor was found.
    """
    pts = np.asarray(points)
    if pts.ndim != 2 or pts.shape[1] < 3 or len(pts) == 0:
        return _no_floor("no points")
    cand = _floor_candidates(pts, max_radius, min_radius, min_height, max_tilt_deg)
    if len(cand[0]) < max(3, min_inliers):
        return _no_floor(f"only {len(cand[0])} candidate points below the sensor")
    settings = _FitSettings(
        max_radius, min_height, max_height, max_tilt_deg, threshold, hypotheses,
        sample_size, min_inliers, min_spread, max_below, seed,
    )  # fmt: skip
    plane = _fit_plane(*cand, settings)
    if plane.ok or not support:
        return plane
    return _support_estimate(*cand, plane, min_height, max_height, threshold)


def _floor_candidates(
    pts: np.ndarray, max_radius: float, min_radius: float, min_height: float, max_tilt_deg: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Step 1: x, y, z (each (M,) float32, sensor frame, m) of the points that may be floor.

    Finite points with ``min_radius <= r_xy <= max_radius`` lying below the sensor by at
    least ``min_height``, less what the largest tilt lifts a floor at that range
    (``z < -min_height + r tan(max_tilt)``): walls, tall objects and the ceiling mostly
    drop out, the floor of a tilted sensor stays in.
    """
    x = pts[:, 0].astype(np.float32, copy=False)
    y = pts[:, 1].astype(np.float32, copy=False)
    z = pts[:, 2].astype(np.float32, copy=False)
    r2 = x * x + y * y
    tan_tilt = math.tan(math.radians(max_tilt_deg))
    # z < -min_height + r tan(tilt)  <=>  lift < 0 or lift^2 < r^2 tan^2; NaN compares False
    lift = z + np.float32(min_height)
    cand = (
        (r2 >= np.float32(min_radius**2))
        & (r2 <= np.float32(max_radius**2))
        & ((lift < 0) | (lift * lift < r2 * np.float32(tan_tilt**2)))
    )
    idx = np.flatnonzero(cand)
    return x[idx], y[idx], z[idx]


def _support_estimate(
    cx: np.ndarray,
    cy: np.ndarray,
    cz: np.ndarray,
    plane: FloorEstimate,
    min_height: float,
    max_height: float,
    threshold: float,
) -> FloorEstimate:
    """Step 4: the support level (:func:`_support_floor`), level, when the plane failed;
    else the failed ``plane`` itself."""
    found = _support_floor(cx, cy, cz, min_height, max_height, threshold)
    if found is None:
        return plane
    below = cz < -found - 0.15
    inl = np.abs(cz + found) < threshold
    return FloorEstimate(
        found, 0.0, 0.0, float(inl.mean()), True, int(inl.sum()), "support",
        f"no floor plane ({plane.reason}); {int(below.sum())} points under the support level",
    )  # fmt: skip


def _fit_plane(cx: np.ndarray, cy: np.ndarray, cz: np.ndarray, s: _FitSettings) -> FloorEstimate:
    """Steps 2 and 3 of :func:`estimate_floor` on the candidates ((M,) float32 arrays, m)."""
    guess = _ransac_plane(cx, cy, cz, s)
    if guess is None:
        return _no_floor("no near-horizontal plane below the sensor")
    fit = _refine_plane(cx, cy, cz, guess, s)
    if isinstance(fit, FloorEstimate):
        return fit
    return _check_plane(cx, cy, cz, fit, s)


def _lowest_per_cell(sx: np.ndarray, sy: np.ndarray, sz: np.ndarray) -> np.ndarray:
    """Indices of the lowest of the (M,) points in each 1 m x-y cell (all if < 3 cells)."""
    m = len(sx)
    key = np.floor(sx).astype(np.int64) * 4096 + np.floor(sy).astype(np.int64)
    order = np.lexsort((sz, key))
    first = np.ones(m, bool)
    first[1:] = key[order[1:]] != key[order[:-1]]
    return order[first] if first.sum() >= 3 else np.arange(m)


def _ransac_plane(
    cx: np.ndarray, cy: np.ndarray, cz: np.ndarray, s: _FitSettings
) -> tuple[float, float, float] | None:
    """Step 2: the best RANSAC plane as ``z = a x + b y + c`` (a, b slopes, c m), or None.

    ``s.hypotheses`` planes through 3 of the lowest points of 1 m cells (from a
    ``s.sample_size`` subsample: mostly floor points), scored by the floor *area* their
    inliers (distance < 2 ``threshold``) cover, each inlier weighted by r^2 because a
    rotating LiDAR's point density falls with 1/r^2, *less* the area of the points more
    than 3 ``threshold`` under the plane: the floor has almost nothing under it, while a
    desk top, the robot's deck or a plane tilted across the floor has the floor under it,
    and the few stray points under the floor (multipath, noise) never form a plane.
    Planes steeper than ``max_tilt_deg`` or not ``min_height..max_height`` below the
    sensor are rejected.
    """
    rng = np.random.default_rng(s.seed)
    n_cand = len(cx)
    m = min(s.sample_size, n_cand)
    sub = rng.integers(0, n_cand, size=m) if n_cand > m else np.arange(m)  # repeats: harmless
    sx, sy, sz = (v[sub].astype(np.float64) for v in (cx, cy, cz))
    # hypotheses through the lowest sampled point of each 1 m cell: mostly floor points
    low = _lowest_per_cell(sx, sy, sz)
    tri = low[rng.integers(0, len(low), size=(s.hypotheses, 3))]
    p = np.stack([sx, sy, sz], axis=1)
    p0, p1, p2 = p[tri[:, 0]], p[tri[:, 1]], p[tri[:, 2]]
    normal = np.cross(p1 - p0, p2 - p0)
    norm = np.sqrt((normal * normal).sum(axis=1))
    good = norm > 1e-6
    normal[good] /= norm[good, None]
    normal[normal[:, 2] < 0] *= -1.0
    height = -(normal * p0).sum(axis=1)  # plane: n . p + height = 0
    good &= normal[:, 2] >= math.cos(math.radians(s.max_tilt_deg))
    good &= (height >= s.min_height) & (height <= s.max_height)
    if not good.any():
        return None
    normal, height = normal[good], height[good]
    dist = (
        sx[:, None] * normal[None, :, 0]
        + sy[:, None] * normal[None, :, 1]
        + sz[:, None] * normal[None, :, 2]
        + height[None, :]
    )
    # the floor area the inliers cover: each counts r^2 (clipped to 1..max_radius/2 m);
    # element-wise (no BLAS threads)
    weight = np.clip(sx * sx + sy * sy, 1.0, (s.max_radius / 2) ** 2)
    on = np.where(np.abs(dist) < 2 * s.threshold, weight[:, None], 0.0).sum(axis=0)
    # the floor has (almost) nothing under it: a table top, a platform or a plane tilted
    # across the floor has the floor under it, and each point under cancels one on it
    under = np.where(dist < -3 * s.threshold, weight[:, None], 0.0).sum(axis=0)
    pick = int(np.argmax(on - under))
    nv = normal[pick]
    return -nv[0] / nv[2], -nv[1] / nv[2], -height[pick] / nv[2]


@dataclass(frozen=True)
class _PlaneFit:
    """A least-squares floor plane ``z = a x + b y + c`` and its inliers' x-y moments.

    ``sxx``, ``sxy``, ``syy``: centred second moments of the inliers' x, y (m^2);
    ``det = sxx syy - sxy^2``; ``count``: the inliers of the last round.
    """

    a: float
    b: float
    c: float
    sxx: float
    sxy: float
    syy: float
    det: float
    count: int


def _refine_plane(
    cx: np.ndarray,
    cy: np.ndarray,
    cz: np.ndarray,
    guess: tuple[float, float, float],
    s: _FitSettings,
) -> _PlaneFit | FloorEstimate:
    """Step 3a: least squares ``z = a x + b y + c`` on at most ``s.fit_size`` candidates
    (an even stride through them) within 4, 2 and 1 ``threshold`` of the plane; a
    "no floor" estimate when the inliers vanish or lie on a line."""
    a, b, c = guess
    n_cand = len(cx)
    step = -(-n_cand // s.fit_size)
    fx, fy, fz = (v[::step].astype(np.float64) for v in (cx, cy, cz))
    sxx = sxy = syy = det = 0.0
    cnt = 0
    for k in (4.0, 2.0, 1.0):
        resid = fz - (a * fx + b * fy + c)
        inl = np.abs(resid) < k * s.threshold * math.sqrt(1.0 + a * a + b * b)
        cnt = int(inl.sum())
        if cnt < 3:
            return _no_floor("the plane lost its inliers in the refinement", 0.0, cnt)
        ix, iy, iz = fx[inl], fy[inl], fz[inl]
        mx, my, mz = ix.mean(), iy.mean(), iz.mean()
        dx, dy, dz = ix - mx, iy - my, iz - mz
        # element-wise sums, not BLAS dot products: no thread pool on a shared CPU
        sxx, sxy, syy = float((dx * dx).sum()), float((dx * dy).sum()), float((dy * dy).sum())
        sxz, syz = float((dx * dz).sum()), float((dy * dz).sum())
        det = sxx * syy - sxy * sxy
        if det <= 1e-9 * max(sxx * syy, 1e-12):
            return _no_floor("the floor points lie on a line", cnt / n_cand, cnt)
        a = (sxz * syy - syz * sxy) / det
        b = (syz * sxx - sxz * sxy) / det
        c = mz - a * mx - b * my
    return _PlaneFit(a, b, c, sxx, sxy, syy, det, cnt)


def _check_plane(
    cx: np.ndarray, cy: np.ndarray, cz: np.ndarray, fit: _PlaneFit, s: _FitSettings
) -> FloorEstimate:
    """Step 3b: the fitted plane as a pose, checked on all candidates.

    At least ``min_inliers`` inliers, their x-y spread (smaller principal standard
    deviation) at least ``min_spread`` m so that the tilt is determined, at most
    ``max_below`` x the inliers of the candidates lying more than 3 ``threshold`` *under*
    the plane (else it is a table or a platform, not the floor), tilt and height within
    their bounds; the first failed check is the ``reason``.
    """
    a, b, c = fit.a, fit.b, fit.c
    tr, dt = (fit.sxx + fit.syy) / fit.count, fit.det / (fit.count * fit.count)
    spread = math.sqrt(max(0.0, tr / 2 - math.sqrt(max(0.0, tr * tr / 4 - dt))))
    nrm = math.sqrt(1.0 + a * a + b * b)
    normal_up = np.array([-a, -b, 1.0]) / nrm
    h, roll, pitch = _plane_to_pose(normal_up, -c / nrm)
    tilt = math.degrees(math.acos(min(1.0, float(normal_up[2]))))
    # the counts on every candidate (float32: one pass)
    resid32 = cz - (np.float32(a) * cx + np.float32(b) * cy + np.float32(c))
    cnt = int((np.abs(resid32) < np.float32(s.threshold * nrm)).sum())
    below = int((resid32 < np.float32(-3 * s.threshold * nrm)).sum())
    reason = ""
    if cnt < s.min_inliers:
        reason = f"{cnt} floor inliers (< {s.min_inliers})"
    elif spread < s.min_spread:
        reason = f"floor inliers spread {spread:.2f} m (< {s.min_spread:g} m)"
    elif below > s.max_below * cnt:
        reason = f"{below} points lie under the plane {h:.2f} m below the sensor ({cnt} on it)"
    elif tilt > s.max_tilt_deg:
        reason = f"floor tilt {tilt:.1f} deg (> {s.max_tilt_deg:g})"
    elif not s.min_height <= h <= s.max_height:
        reason = f"sensor height {h:.2f} m outside {s.min_height:g}..{s.max_height:g} m"
    return FloorEstimate(h, roll, pitch, cnt / len(cx), not reason, cnt, "plane", reason)


def _support_floor(
    cx: np.ndarray,
    cy: np.ndarray,
    cz: np.ndarray,
    min_height: float,
    max_height: float,
    threshold: float,
    cell: float = 0.5,
    min_cells: int = 6,
) -> float | None:
    """Sensor height (m) of the lowest level the lowest points of >= ``min_cells`` cells share.

    The floor is the lowest level on which at least ``min_cells`` of the ``cell`` (0.5 m)
    cells' lowest points agree (within 2 ``threshold``) -- the feet of chairs, tables and
    walls stand on it -- provided at most a quarter as many cells (or 2) bottom out under
    it; None when there is no such level.
    """
    key = np.floor(cx / cell).astype(np.int64) * 65536 + np.floor(cy / cell).astype(np.int64)
    uniq, inv = np.unique(key, return_inverse=True)
    lowest = np.full(len(uniq), np.inf)
    np.minimum.at(lowest, inv, cz)
    lowest = np.sort(lowest[(lowest <= -min_height) & (lowest >= -max_height)])
    band = 2 * threshold
    # for each cell minimum, how many cell minima lie within [v, v + band]
    counts = np.searchsorted(lowest, lowest + band, side="right") - np.arange(len(lowest))
    hits = np.flatnonzero(counts >= min_cells)
    if len(hits) == 0:
        return None
    i = int(hits[0])
    agree = int(counts[i])
    # the level must be the lowest structure: few cells bottom out clearly under it
    if i > max(2, agree // 4):
        return None
    return -float(np.median(lowest[i : i + agree]))


class FloorSmoother:
    """Exponential smoothing of per-scan floor estimates for a stream (the ROS node).

    ``update`` blends each good estimate into the running pose: ``s <- w s + (1 - w) e``
    for height, roll and pitch. A jump larger than ``reset_height`` m or ``reset_tilt_deg``
    degrees (the robot drove onto a ramp, the sensor was remounted) restarts from the new
    estimate; a scan without a floor keeps the last pose.

    Args:
        weight: weight of the past, in [0, 1) (0: every scan on its own).
        reset_height: height jump that restarts the smoothing, m.
        reset_tilt_deg: roll or pitch jump that restarts it, degrees.
    """

    def __init__(
        self, weight: float = 0.8, reset_height: float = 0.15, reset_tilt_deg: float = 2.0
    ) -> None:
        if not 0.0 <= weight < 1.0:
            raise ConfigError(f"smoothing weight must be in [0, 1), got {weight}")
        self.weight = float(weight)
        self.reset_height = float(reset_height)
        self.reset_tilt = math.radians(reset_tilt_deg)
        self.pose: FloorPose | None = None

    def reset(self) -> None:
        """Forget the past (the next good estimate is taken as it is)."""
        self.pose = None

    def update(self, estimate: FloorEstimate) -> FloorPose | None:
        """Blend in one estimate; the smoothed pose (None before the first good estimate)."""
        if not estimate.ok:
            return self.pose
        e = estimate.pose()
        s = self.pose
        if (
            s is None
            or abs(e.height - s.height) > self.reset_height
            or abs(e.roll - s.roll) > self.reset_tilt
            or abs(e.pitch - s.pitch) > self.reset_tilt
        ):
            self.pose = e
        else:
            w = self.weight
            self.pose = FloorPose(
                w * s.height + (1 - w) * e.height,
                w * s.roll + (1 - w) * e.roll,
                w * s.pitch + (1 - w) * e.pitch,
            )
        return self.pose
