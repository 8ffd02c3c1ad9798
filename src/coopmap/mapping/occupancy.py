"""Occupancy (step 6 of Algorithm A1): segmentation patches, free-space evidence, painting.

* :meth:`Occupancy.crop`: each matched instance's segmentation pixels accumulate into its
  patch, centred on the instance so that it moves with it; the patch turns with the
  heading only while the instance moves (``patch.follow_speed``), so a standing
  object's patch does not turn with a wandering heading estimate.
* :meth:`Occupancy.shape_axes`: the axis of a standing elongated instance from its
  painted patch's second moments (the segmentation shows a table's axis more reliably
  than the network's yaw).
* :meth:`Occupancy.observe`: what each robot's segmentation says about the footprints
  of the instances it should see this cycle (inside its BEV region, in range, not
  hidden behind the static map, another instance or segmented pixels): supported (an
  object, or returns above the floor, are there) or empty (free space). Track management
  turns that into existence.
* :meth:`Occupancy.labels`: which confirmed instance owns each map cell
  (:func:`coopmap.mapping.render.paint_instances`; with ``patch.clip_to_box`` a patch
  paints only inside its filtered box, which bounds the coarse segmentation's blobs),
  the input of the three map modes.
"""

from __future__ import annotations

import math

import numpy as np

from coopmap.bev.geometry import BEVGeometry
from coopmap.classes import OBSTACLE
from coopmap.geometry import fold_angles
from coopmap.mapping import render as _render
from coopmap.mapping.association import Detections, Pairs, close_pairs, firsts
from coopmap.mapping.config import MappingConfig
from coopmap.mapping.estimation import heading, predicted_xy
from coopmap.mapping.instances import InstanceStore, RobotFrame, unique_slots
from coopmap.mapping.static_map import StaticMap

__all__ = ["Occupancy", "Sightings"]


_EMPTY = np.zeros(0, np.int64)
_WINDOW_STEPS = np.array(
    [4, 6, 9, 13, 18, 24, 32, 48, 64]
)  # half-window sizes of crop batches, cells
_SUPPORT_MAX_SAMPLES = 128  # per side of a footprint in the support test


def _bounds(frame: RobotFrame) -> tuple[float, float, float, float]:
    g = frame.geometry
    return (g.min_x, g.max_x, g.min_y, g.max_y)


def _crop_batches(half_l: np.ndarray, half_w: np.ndarray, res: float) -> list[np.ndarray]:
    """Index arrays of the instances to crop together: by window size buckets (cells),
    one batch of the largest window when there are few."""
    ni = math.ceil(float(half_l.max()) / res) + 1
    nj = math.ceil(float(half_w.max()) / res) + 1
    if len(half_l) * (2 * ni + 1) * (2 * nj + 1) <= 20000:
        return [np.arange(len(half_l))]
    last = len(_WINDOW_STEPS) - 1  # a patch never exceeds the largest
    bi = np.minimum(np.searchsorted(_WINDOW_STEPS, np.ceil(half_l / res)), last)
    bj = np.minimum(np.searchsorted(_WINDOW_STEPS, np.ceil(half_w / res)), last)
    key = bi * len(_WINDOW_STEPS) + bj
    order = np.argsort(key, kind="stable")
    return np.split(order, np.flatnonzero(np.diff(key[order])) + 1)


def _grid_values(
    geo: BEVGeometry, maps: np.ndarray, src: np.ndarray | int, px: np.ndarray, py: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """int64 values of class maps ``maps`` (F, rows, cols) on grid ``geo`` at sensor-frame
    points (``px``, ``py``) of map ``src`` (broadcast to them), 0 outside the grid, and
    their cells (row x cols + col; -1 outside)."""
    r = np.floor((px - geo.min_x) / geo.res_x).astype(np.int64)
    q = np.floor((py - geo.min_y) / geo.res_y).astype(np.int64)
    rows, cols = maps.shape[1:]
    ok = (r >= 0) & (r < rows) & (q >= 0) & (q < cols)
    vals = np.zeros(r.shape, np.int64)
    idx = (np.broadcast_to(src, r.shape)[ok], r[ok], q[ok])
    vals[ok] = maps[idx]
    cell = np.where(ok, r * cols + q, -1)
    return vals, cell


class Sightings:
    """Which robot frame should see which instance this cycle, and what it showed.

    Attributes: (K,) arrays ``frame`` (index into the cycle's frames), ``slot``,
    ``support`` (bool: the frame's segmentation shows an object in the footprint).
    """

    def __init__(self, frame: np.ndarray, slot: np.ndarray, support: np.ndarray) -> None:
        self.frame, self.slot, self.support = frame, slot, support

    @classmethod
    def empty(cls) -> Sightings:
        return cls(_EMPTY, _EMPTY, np.zeros(0, bool))

    def __len__(self) -> int:
        return len(self.slot)


class Occupancy:
    """Patches, free-space observations and the painted labels of a builder."""

    def __init__(self, store: InstanceStore, config: MappingConfig, static_map: StaticMap) -> None:
        self.store, self.config, self.static_map = store, config, static_map
        res = static_map.resolution
        cells = max(3, math.ceil(config.patch.size / res))
        self.patch_axis = (np.arange(cells) - (cells - 1) / 2) * res  # (P,) m
        self._patch_res = float(self.patch_axis[1] - self.patch_axis[0])  # m (~ res)
        self._r2 = self.patch_axis[:, None] ** 2 + self.patch_axis[None, :] ** 2  # (P, P) m^2
        self._ones = np.ones(cells)  # (P,)
        self._decay = np.array([1.0, config.patch.decay], np.float32)  # unobserved, observed
        self._cycle = 0
        self._maps_of: list[RobotFrame] | None = None  # the frames of self._stacked
        self._stacked = np.zeros((0, 0, 0), np.uint8)
        self._poses_of: list[RobotFrame] | None = None  # the frames of self._pose_rows
        self._pose_rows = np.zeros((0, 3))

    # patches ----------------------------------------------------------------------------
    def crop(self, frames: list[RobotFrame], det: Detections, pairs: Pairs) -> None:
        """Accumulate each matched instance's segmentation pixels into its patch.

        An instance adds one observation per cycle, from one of the sources that saw it
        (they take turns from cycle to cycle, so that all viewpoints reach the patch).
        Its patch cells inside its box (+ margin) are sampled (inverse warping) in that
        source's class map at the instance's filtered pose at the source's stamp: a cell
        is observed when it falls inside the class map, a hit when the class map shows
        an object there (``patch.class_agnostic``; else the instance's class). Observed
        cells' evidence decays by ``patch.decay`` per observation. Instances are batched
        by window size, each batch one dense (S, ni, nj) array.
        """
        keep = ~self.store.is_robot[pairs.slots]
        rows, slots = pairs.rows[keep], pairs.slots[keep]
        if not len(rows):
            return
        self._cycle += 1
        if np.bincount(slots).max() > 1:  # one source per instance this cycle
            one = firsts(slots, (det.frame[rows] + self._cycle) % len(frames))
            rows, slots = rows[one], slots[one]
        src, stamp = det.frame[rows], det.stamp[rows]
        moving = self._moving(slots)
        self._follow_heading(slots, stamp, moving)
        extent = self._crop_extent(slots, moving)
        geo = frames[0].geometry
        if any(f.geometry is not geo and f.geometry != geo for f in frames):  # one by one
            for k in np.unique(src).tolist():
                sel = src == k
                self._crop_batch(
                    [frames[k]],
                    np.zeros(int(sel.sum()), np.int64),
                    stamp[sel],
                    slots[sel],
                    frames[k].class_map[None],
                    (extent[0][sel], extent[1][sel], extent[2][sel]),
                )
            return
        self._crop_batch(frames, src, stamp, slots, self._maps(frames), extent)

    def _moving(self, slots: np.ndarray) -> np.ndarray:
        """(K,) bool: the instance moves faster than ``patch.follow_speed``."""
        v = self.store.kx[:, :, 1].take(slots, axis=0)
        moving: np.ndarray = np.hypot(v[:, 0], v[:, 1]) > self.config.patch.follow_speed
        return moving

    def _follow_heading(self, slots: np.ndarray, stamp: np.ndarray, moving: np.ndarray) -> None:
        """The patches of ``moving`` instances turn with their headings (at ``stamp``)."""
        if np.count_nonzero(moving):
            s = slots[moving]
            self.store.patch_yaw[s] = heading(
                self.store, s, stamp[moving], self.config.heading_coast_time
            )

    def _crop_extent(
        self, slots: np.ndarray, moving: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(K,) half extents (along, across the patch frame) of the observed cells, m, and
        whether they are a circle: the box + margin for a ``moving`` instance (its patch
        turns with it), the circle about the diagonal + margin for a standing one
        (whatever its heading estimate)."""
        st, margin = self.store, self.config.patch.margin
        length, width = st.l[slots], st.w[slots]
        half_l, half_w = length / 2 + margin, width / 2 + margin
        still = ~moving
        radius = np.hypot(length, width) / 2 + margin
        return np.where(still, radius, half_l), np.where(still, radius, half_w), still

    def _crop_batch(
        self,
        frames: list[RobotFrame],
        src: np.ndarray,
        stamp: np.ndarray,
        slots: np.ndarray,
        maps: np.ndarray,
        extent: tuple[np.ndarray, np.ndarray, np.ndarray],
    ) -> None:
        """Crop distinct ``slots`` (S,) from class maps ``maps`` (F, rows, cols) of
        ``frames``: source ``src`` (S,) at ``stamp`` (S,) s, ``extent`` as
        :meth:`_crop_extent` gives it."""
        st = self.store
        geo = frames[0].geometry
        # the instance's pose in the source's sensor frame, at the source's stamp
        pose = self._poses(frames).take(src, axis=0)  # (S, 3)
        xy = predicted_xy(st, slots, stamp, self.config.coast_time)
        dx, dy = xy[:, 0] - pose[:, 0], xy[:, 1] - pose[:, 1]
        cr, sr = np.cos(pose[:, 2]), np.sin(pose[:, 2])
        r0 = (cr * dx + sr * dy - geo.min_x) / geo.res_x  # continuous pixel (row, col)
        c0 = (-sr * dx + cr * dy - geo.min_y) / geo.res_y
        yaw = st.patch_yaw[slots] - pose[:, 2]
        cy, sy = np.cos(yaw), np.sin(yaw)
        half_l, half_w, disc = extent
        flat_maps = maps.reshape(-1)
        batches = _crop_batches(half_l, half_w, self._patch_res)
        if len(batches) == 1:  # one dense batch: S x ni x nj cells
            self._crop_window(geo, flat_maps, src, slots, r0, c0, cy, sy, half_l, half_w, disc)
            return
        for k in batches:
            self._crop_window(
                geo, flat_maps, src[k], slots[k], r0[k], c0[k], cy[k], sy[k],
                half_l[k], half_w[k], disc[k],
            )  # fmt: skip

    def _crop_window(
        self,
        geo: BEVGeometry,
        flat_maps: np.ndarray,
        src: np.ndarray,
        slots: np.ndarray,
        r0: np.ndarray,
        c0: np.ndarray,
        cy: np.ndarray,
        sy: np.ndarray,
        half_l: np.ndarray,
        half_w: np.ndarray,
        disc: np.ndarray,
    ) -> None:
        """One dense batch of :meth:`_crop_batch`: distinct ``slots`` (S,) centred at the
        continuous pixel (``r0``, ``c0``) of source ``src``'s class map, the patch frame
        turned by (``cy``, ``sy``) (cos, sin) from the sensor frame; the cells within
        ``half_l`` / ``half_w`` (m; a circle of radius ``half_l`` where ``disc``)."""
        st, pcfg = self.store, self.config.patch
        axis, p = self.patch_axis, len(self.patch_axis)
        res, mid = self._patch_res, (p - 1) // 2
        # the batch's largest extent: cells beyond it are never observed (|u| > half_l:
        # ceil(half_l / res) + 1 cells is one cell more than needed, kept as the reach of
        # the border test below, the window itself is the cells up to ceil(half_l / res))
        ri, rj = math.ceil(float(half_l.max()) / res), math.ceil(float(half_w.max()) / res)
        hi, hj = min(ri, mid), min(rj, mid)
        u = axis[mid - hi : mid + hi + 1]  # (ni,) along the patch frame, m
        v = axis[mid - hj : mid + hj + 1]  # (nj,) to its left, m
        c, s = cy[:, None], sy[:, None]
        rowf = (r0[:, None] + c * u / geo.res_x)[:, :, None] - (s * v / geo.res_x)[:, None, :]
        colf = (c0[:, None] + s * u / geo.res_y)[:, :, None] + (c * v / geo.res_y)[:, None, :]
        r2 = self._r2[None, mid - hi : mid + hi + 1, mid - hj : mid + hj + 1]  # (1, ni, nj)
        hl, hw = half_l[:, None, None], half_w[:, None, None]
        discs = np.count_nonzero(disc)
        if discs == len(disc):
            obs = r2 <= hl**2
        else:
            au, av = np.abs(u)[None, :, None], np.abs(v)[None, None, :]
            obs = (au <= hl) & (av <= hw)  # boxes, then the circles
            if discs:
                obs[disc] = r2 <= hl[disc] ** 2
        # the window's reach in pixels: a window wholly inside the class map needs no test
        u_end, v_end = axis[mid + min(ri + 1, mid)], axis[mid + min(rj + 1, mid)]
        acy, asy = np.abs(cy), np.abs(sy)
        reach_r = (acy * u_end + asy * v_end) / geo.res_x
        reach_c = (asy * u_end + acy * v_end) / geo.res_y
        inside = (r0 - reach_r >= 0) & (r0 + reach_r < geo.rows)
        inside &= (c0 - reach_c >= 0) & (c0 + reach_c < geo.cols)
        out = (~inside).nonzero()[0]  # the windows that may reach beyond the class map
        if len(out):
            rf, cf = rowf[out], colf[out]
            obs[out] &= (rf >= 0) & (rf < geo.rows) & (cf >= 0) & (cf < geo.cols)
        # in the grid, truncation is the floor (integer arithmetic, in place)
        lin = rowf.astype(np.int32)
        lin *= np.int32(geo.cols)
        lin += colf.astype(np.int32)
        lin += (src * (geo.rows * geo.cols)).astype(np.int32)[:, None, None]
        val = flat_maps.take(lin, mode="clip")  # (unobserved cells: masked below)
        if pcfg.class_agnostic:  # an obstacle cell (returns, no class) is not a footprint
            hit = (val > 0) & (val != OBSTACLE)
        else:
            hit = val == (st.cls[slots] + 1)[:, None, None]
        hit &= obs
        # the batch's slots are distinct: a dense read-modify-write of their windows;
        # observed cells decay, the others are kept (x 1 and + 0 are exact; one factor
        # array for both is much cheaper than a masked multiply, ``where=obs``)
        win = (slots, slice(mid - hi, mid + hi + 1), slice(mid - hj, mid + hj + 1))
        factor = self._decay.take(obs.view(np.uint8))  # (S, ni, nj) float32: decay or 1
        hits, seen = st.patch_hits[win], st.patch_obs[win]  # (copies)
        hits *= factor
        hits += hit
        seen *= factor
        seen += obs
        st.patch_hits[win], st.patch_obs[win] = hits, seen
        st.has_patch[slots[hit.any(axis=(1, 2))]] = True

    def shape_axes(self, slots: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The box axis of standing instances from their painted patches' shape.

        For each of ``slots`` (K,) that stands (slower than ``patch.follow_speed``) and
        whose box is at least ``yaw.shape_elongation`` times longer than wide: the
        second moments of its painted patch cells (hits / observations >=
        ``occupied_ratio``, within half its longer side + margin of its centre) give
        the long axis; where the patch is as elongated as well, the box axis (along l)
        is that axis (turned by pi/2 when w > l).

        Returns:
            (K,) float64 axis, rad (modulo pi, map frame), and (K,) bool where it is valid.
        """
        if not len(slots):
            return np.zeros(0), np.zeros(0, bool)
        uslots, inv = unique_slots(slots, self.store.capacity)
        axis_u, ok_u = self._shape_axes(uslots)
        return axis_u[inv], ok_u[inv]

    def _shape_axes(self, slots: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`shape_axes` of distinct ``slots``."""
        st, pcfg, ycfg = self.store, self.config.patch, self.config.yaw
        out, ok = np.zeros(len(slots)), np.zeros(len(slots), bool)
        w, length = st.w[slots], st.l[slots]
        long, short = np.maximum(w, length), np.minimum(w, length)
        cand = (long >= ycfg.shape_elongation * short) & st.has_patch[slots]
        cand[cand] = ~self._moving(slots[cand])
        if not np.count_nonzero(cand):
            return out, ok
        c = slots[cand]
        axis, mid = self.patch_axis, (len(self.patch_axis) - 1) // 2
        res = self._patch_res
        reach = long[cand] / 2 + pcfg.margin
        h = min(int(np.ceil(reach.max() / res)), mid)
        win = slice(mid - h, mid + h + 1)
        u = axis[win]
        obs, hits = st.patch_obs[c, win, win], st.patch_hits[c, win, win]
        painted = (obs >= pcfg.min_observations) & (hits >= pcfg.occupied_ratio * obs)
        painted &= self._r2[None, win, win] <= (reach**2)[:, None, None]
        wt = painted.astype(np.float64)
        ones = self._ones[: len(u)]  # (sums of 0 / 1 by matmul: exact, faster than .sum)
        rows, cols = wt @ ones, ones @ wt  # (K, n) marginals
        n = rows.sum(axis=1)
        u2 = u**2
        su, sv, suu, svv = rows @ u, cols @ u, rows @ u2, cols @ u2
        suv = (wt @ u) @ u
        nn = np.maximum(n, 1.0)
        cuu, cvv = suu / nn - (su / nn) ** 2, svv / nn - (sv / nn) ** 2
        cuv = suv / nn - su * sv / nn**2
        phi = 0.5 * np.arctan2(2 * cuv, cuu - cvv)  # the long axis in the patch frame
        spread = np.hypot((cuu - cvv) / 2, cuv)
        l1, l2 = (cuu + cvv) / 2 + spread, (cuu + cvv) / 2 - spread
        elongated = l1 >= ycfg.shape_elongation**2 * np.maximum(l2, 1e-12)
        good = (n >= 8) & elongated
        across = w[cand] > length[cand]  # the long side is w: the heading is across it
        out[cand] = fold_angles(st.patch_yaw[c] + phi + np.pi / 2 * across)
        ok[cand] = good
        return out, ok

    # free space -------------------------------------------------------------------------
    def observe(
        self, frames: list[RobotFrame], now: float, matched: tuple[np.ndarray, np.ndarray]
    ) -> Sightings:
        """The (frame, instance) pairs in which the frame's robot should see the instance's
        footprint but none of its detections matched it (``matched``: (frame, slot) arrays
        of this cycle's matches), and whether its segmentation shows an object there.

        Should see: the footprint (its circumscribed circle) lies inside the frame's
        BEV region with ``existence.border`` to spare, within ``existence.max_range`` of
        the sensor; the instance moves slower than ``existence.max_speed``; the line of
        sight from the sensor to the footprint crosses no occupied static-map cell, no
        other instance and no segmented pixel (samples every ``occlusion_step`` m).
        Support: at least ``support_cells`` class-map cells of the footprint, grown by
        ``support_margin`` on every side, show an object or an
        :data:`~coopmap.classes.OBSTACLE` (returns above the floor) in the class map: free
        space is a footprint the robot sees empty, not one its network misses. A LiDAR
        sees only an object's near faces (its far part is hidden behind them, empty in the
        class map) and the instance may sit a little off them: a face reaching through
        the grown footprint is support. Obstacle cells block the line of sight like
        segmented ones.
        """
        ecfg, st = self.config.existence, self.store
        act = st.active()
        act = act[~st.is_robot[act]]
        if not len(act) or not frames:
            return Sightings.empty()
        v = st.kx[:, :, 1].take(act, axis=0)
        act = act[np.hypot(v[:, 0], v[:, 1]) <= ecfg.max_speed]
        if not len(act):
            return Sightings.empty()
        xy = predicted_xy(st, act, now, self.config.coast_time)
        radius = np.hypot(st.w[act], st.l[act]) / 2
        pose = self._poses(frames)  # (F, 3)
        # every instance in every frame's sensor frame (F, M)
        dx = xy[None, :, 0] - pose[:, None, 0]
        dy = xy[None, :, 1] - pose[:, None, 1]
        c, s = np.cos(pose[:, 2])[:, None], np.sin(pose[:, 2])[:, None]
        lx, ly = c * dx + s * dy, -s * dx + c * dy
        rad = radius[None, :] + ecfg.border
        geo = frames[0].geometry  # (F or 1, 4) min_x, max_x, min_y, max_y
        shared = all(f.geometry is geo for f in frames)
        g = np.array([_bounds(f) for f in (frames[:1] if shared else frames)])
        inside = (
            (lx - rad >= g[:, 0, None])
            & (lx + rad <= g[:, 1, None])
            & (ly - rad >= g[:, 2, None])
            & (ly + rad <= g[:, 3, None])
        )
        inside &= np.hypot(lx, ly) <= ecfg.max_range
        fk, mk = np.nonzero(inside)
        if len(fk) and len(matched[0]):  # a frame that matched the instance supports it
            seen = np.zeros(len(frames) * st.capacity, bool)
            seen[matched[0] * st.capacity + matched[1]] = True
            unmatched = ~seen[fk * st.capacity + act[mk]]
            fk, mk = fk[unmatched], mk[unmatched]
        if not len(fk):
            return Sightings.empty()
        slots = act[mk]
        yaw = heading(st, slots, now, self.config.heading_coast_time)  # (only where needed)
        support = self._support(frames, fk, lx[fk, mk], ly[fk, mk], yaw - pose[fk, 2], slots)
        visible = ~self._occluded(frames, fk, lx[fk, mk], ly[fk, mk], radius[mk], slots, xy, act)
        return Sightings(fk[visible], slots[visible], support[visible])

    def _support(
        self,
        frames: list[RobotFrame],
        fk: np.ndarray,
        lx: np.ndarray,
        ly: np.ndarray,
        lyaw: np.ndarray,
        slots: np.ndarray,
    ) -> np.ndarray:
        """(K,) bool: the class map of frame ``fk`` (K,) shows an object in ``slots``'
        footprints (K,), grown by ``existence.support_margin``, at sensor-frame ``lx``,
        ``ly`` (K,) m, heading ``lyaw`` (K,) rad: ``existence.support_cells`` cells or
        more (sampled at half the finest cell size)."""
        st, ecfg = self.store, self.config.existence
        res = 0.5 * min(min(f.geometry.res_x, f.geometry.res_y) for f in frames)
        half_l = st.l[slots] / 2 + ecfg.support_margin  # (K,)
        half_w = st.w[slots] / 2 + ecfg.support_margin
        nu = min(2 * math.ceil(float(half_l.max()) / res) + 1, _SUPPORT_MAX_SAMPLES)
        nv = min(2 * math.ceil(float(half_w.max()) / res) + 1, _SUPPORT_MAX_SAMPLES)
        u = np.linspace(-1.0, 1.0, nu)[None, :, None] * half_l.max()  # (1, nu, 1) along
        v = np.linspace(-1.0, 1.0, nv)[None, None, :] * half_w.max()  # (1, 1, nv) left
        inside = (np.abs(u) <= half_l[:, None, None]) & (np.abs(v) <= half_w[:, None, None])
        c, s = np.cos(lyaw)[:, None, None], np.sin(lyaw)[:, None, None]
        px = lx[:, None, None] + c * u - s * v  # (K, nu, nv)
        py = ly[:, None, None] + s * u + c * v
        vals, cells = self._class_map_values(frames, fk, px, py)
        hit = (vals > 0) & inside
        k = np.broadcast_to(np.arange(len(fk))[:, None, None], hit.shape)[hit]
        ncell = max(f.geometry.rows * f.geometry.cols for f in frames)
        distinct = np.unique(k * ncell + cells[hit]) // ncell  # (sighting of each cell)
        support: np.ndarray = np.bincount(distinct, minlength=len(fk)) >= ecfg.support_cells
        return support

    def _class_map_values(
        self, frames: list[RobotFrame], fk: np.ndarray, px: np.ndarray, py: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Class-map values of frame ``fk`` (K,) at sensor-frame points (K, ...), 0
        outside the grid, and each point's cell (row x cols + col of its frame's grid;
        -1 outside)."""
        out = np.zeros(px.shape, np.int64)
        where = np.full(px.shape, -1, np.int64)
        geo = frames[0].geometry
        if any(f.geometry is not geo and f.geometry != geo for f in frames):  # one by one
            for k in np.flatnonzero(np.bincount(fk)).tolist():
                sel = fk == k
                out[sel], where[sel] = _grid_values(
                    frames[k].geometry, frames[k].class_map[None], 0, px[sel], py[sel]
                )
            return out, where
        src = fk.reshape(fk.shape + (1,) * (px.ndim - 1))
        return _grid_values(geo, self._maps(frames), src, px, py)

    def _poses(self, frames: list[RobotFrame]) -> np.ndarray:
        """(F, 3) float64 the sensor poses (x m, y m, yaw rad; map frame) of ``frames``,
        built once per cycle."""
        if self._poses_of is not frames:
            self._poses_of = frames
            self._pose_rows = np.array([f.pose.as_tuple() for f in frames]).reshape(-1, 3)
        return self._pose_rows

    def _maps(self, frames: list[RobotFrame]) -> np.ndarray:
        """(F, rows, cols) the class maps of this cycle's ``frames`` (one grid), stacked
        once per cycle."""
        if self._maps_of is not frames:
            self._maps_of = frames
            self._stacked = (
                frames[0].class_map[None]
                if len(frames) == 1
                else np.array([f.class_map for f in frames])
            )
        return self._stacked

    def _occluded(
        self,
        frames: list[RobotFrame],
        fk: np.ndarray,
        lx: np.ndarray,
        ly: np.ndarray,
        radius: np.ndarray,
        slots: np.ndarray,
        all_xy: np.ndarray,
        all_slots: np.ndarray,
    ) -> np.ndarray:
        """(K,) bool: something lies on the line of sight from the sensor of frame ``fk``
        to the footprint (stopping ``radius`` + 0.1 m short of its centre)."""
        step = self.config.existence.occlusion_step
        dist = np.hypot(lx, ly)
        reach = np.maximum(dist - radius - 0.1, 0.0)
        n = int(np.ceil(reach.max() / step)) if len(reach) else 0
        if n <= 0:
            return np.zeros(len(fk), bool)
        f = (np.arange(n) + 0.5) * step  # (n,) m along the line
        valid = f[None, :] <= reach[:, None]  # (K, n)
        ux, uy = lx / np.maximum(dist, 1e-9), ly / np.maximum(dist, 1e-9)
        px, py = ux[:, None] * f[None, :], uy[:, None] * f[None, :]
        # segmented pixels (something the LiDAR saw) between sensor and footprint
        blocked = (self._class_map_values(frames, fk, px, py)[0] > 0) & valid
        # the static map (walls, racks)
        pose = self._poses(frames)[fk]
        c, s = np.cos(pose[:, 2])[:, None], np.sin(pose[:, 2])[:, None]
        wx = pose[:, 0, None] + c * px - s * py
        wy = pose[:, 1, None] + s * px + c * py
        smap = self.static_map
        rc = np.floor(smap.world_to_cell(np.stack([wx, wy], axis=-1).reshape(-1, 2))).astype(
            np.int64
        )
        rows, cols = smap.shape
        ok = (rc[:, 0] >= 0) & (rc[:, 0] < rows) & (rc[:, 1] >= 0) & (rc[:, 1] < cols)
        occ = np.zeros(len(rc), bool)
        cell = smap.occupancy[rc[ok, 0], rc[ok, 1]]
        occ[ok] = (cell >= 50) | (cell < 0)  # walls, racks and what lies inside them
        blocked |= occ.reshape(blocked.shape) & valid
        # other instances (their inscribed circles)
        st = self.store
        inner = np.minimum(st.w[all_slots], st.l[all_slots]) / 2
        pts = np.stack([wx[valid], wy[valid]], axis=1)
        owner = np.nonzero(valid)[0]
        if len(pts) and len(all_slots):
            a, b = close_pairs(pts, all_xy, float(inner.max()))
            hit = (all_slots[b] != slots[owner[a]]) & (
                np.hypot(*(pts[a] - all_xy[b]).T) <= inner[b]
            )
            blocked_any = np.zeros(len(fk), bool)
            blocked_any[owner[a[hit]]] = True
            either: np.ndarray = blocked.any(axis=1) | blocked_any
            return either
        any_blocked: np.ndarray = blocked.any(axis=1)
        return any_blocked

    # painting ---------------------------------------------------------------------------
    def labels(self, slots: np.ndarray, now: float) -> np.ndarray:
        """(rows, cols) int64 owner of each map cell as an index into ``slots`` (-1 none)."""
        st, pcfg = self.store, self.config.patch
        xy = (
            predicted_xy(st, slots, now, self.config.coast_time) if len(slots) else np.zeros((0, 2))
        )
        yaw = heading(st, slots, now, self.config.heading_coast_time)
        obs = st.patch_obs[slots]
        ratio = np.where(
            obs >= pcfg.min_observations, st.patch_hits[slots] / np.maximum(obs, 1e-6), 0.0
        )
        patch = np.where(ratio >= pcfg.occupied_ratio, ratio, 0.0).astype(np.float32)
        return _render.paint_instances(
            self.static_map,
            xy,
            yaw,
            st.w[slots],
            st.l[slots],
            patch,
            st.has_patch[slots],
            pcfg.margin,
            patch_yaw=st.patch_yaw[slots],
            clip_to_box=pcfg.clip_to_box,
        )
