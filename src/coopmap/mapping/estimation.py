"""State estimation (step 5 of Algorithm A1): Kalman filters, orientation, footprint.

Every instance carries two constant-velocity filters (:mod:`coopmap.mapping.kalman`):
position (x, y, vx, vy) and the box's **axis** (yaw modulo pi, yaw rate). The axis is
what a LiDAR box detector measures reliably; which way along it the object faces is
the network's weakest output (180-degree flips), so it is kept apart:

* every detection's yaw is folded to within pi/2 of the predicted axis, so a flip never
  moves the filter;
* for classes that are not yaw-symmetric (``classes.py``) the direction along the axis
  is a vote with forgetting (``dir_vote``: > 0 the axis as filtered), each detection
  weighted by its score and by the network's direction confidence (``Boxes.yaw_conf``,
  the length of its (sin, cos) output, or of its projection onto the axis output of a
  ``yaw_axis`` model: short where it cannot tell front from back);
* an instance of a class that drives or walks forwards (``yaw.motion_classes``) and
  moves faster than ``yaw.motion_speed`` takes its heading from its Kalman velocity,
  which also votes for the direction, while the two agree modulo pi (``yaw.motion_gate``:
  during a turn the velocity lags, and the detections lead);
* a box whose w / l order disagrees with its clearly elongated class's (turned by pi/2) is turned back
  and its w and l swapped before it is used;
* a standing instance keeps a histogram of its detections' headings
  (``yaw.still_histogram``); once clear, its mode modulo pi is the axis measurement
  (many views out-vote the outliers a filter would follow), and its full-circle mode
  sets the direction where it clearly out-weighs the opposite one; a moving instance
  of a class that need not face its travel (a holonomic robot, a pushed cart) keeps the
  histogram in its direction of travel instead (``yaw.travel_histogram``): the mode of
  its heading relative to its Kalman velocity, plus that velocity's direction, is the
  measurement (a robot driving a path keeps its angle to it, forwards or sideways);
* a standing instance whose painted patch and box are clearly elongated takes its axis
  from the patch's shape (:meth:`~coopmap.mapping.occupancy.Occupancy.shape_axes`,
  ``yaw.shape_elongation`` / ``yaw.shape_sigma``) instead of the detections' yaw; the
  detections still vote for the direction along it.

The detections of one instance from several sources in one cycle are fused into one
measurement weighted by their scores (mean position at the mean stamp, variance
``sigma**2 / sum(scores)``): exact for sources seeing a constant-velocity object at
slightly different times, and a confident detection weighs more than a doubtful one.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field

import numpy as np

from coopmap.classes import CLASS_NAMES, CLASSES, yaw_symmetric_mask
from coopmap.geometry import fold_angles, wrap_angles
from coopmap.mapping.config import MappingConfig
from coopmap.mapping.instances import InstanceStore, unique_slots
from coopmap.mapping.kalman import cv_init, cv_predict, cv_predicted_variance, cv_step, cv_update

__all__ = [
    "StateEstimator",
    "coast_dt",
    "heading",
    "heading_bins",
    "heading_modes",
    "predicted_axis",
    "predicted_xy",
]

_GROUPS = np.array([c.group for c in CLASSES])
_SYMMETRIC = yaw_symmetric_mask()
_NOMINAL = np.array([c.dims[:2] for c in CLASSES])  # (14, 2) nominal (w, l), m
_ELONG = _NOMINAL[:, 1] - _NOMINAL[:, 0]  # (14,) nominal l - w, m
_SWAPPABLE = np.abs(_ELONG) > 0.32 * _NOMINAL.max(axis=1)  # clearly elongated classes
_ELONG_SIGN = np.sign(_ELONG)  # (14,) +1: nominally longer than wide
_SUM_COLUMNS = np.arange(8)  # the columns of the per-instance sums in StateEstimator.update
_FEW_ROBOTS = 8  # robot_update filters this many robots one by one in Python floats
_NO_ANGLES = np.zeros(0)  # (0,) float64: a _Measurement's unset angle columns (never written)


def coast_dt(
    last_seen: np.ndarray, t_state: np.ndarray, t: np.ndarray | float, coast: float
) -> np.ndarray:
    """(M,) s the filters of instances last seen at ``last_seen`` and fused up to
    ``t_state`` (M,) s are predicted ahead to reach ``t``: never beyond ``coast`` s after
    their last sighting, never back."""
    dt: np.ndarray = np.maximum(np.minimum(t, last_seen + coast) - t_state, 0.0)
    return dt


def _horizon(
    st: InstanceStore, slots: np.ndarray, t: np.ndarray | float, coast: float
) -> np.ndarray:
    return coast_dt(st.last_seen[slots], st.t_state[slots], t, coast)


def predicted_xy(
    st: InstanceStore, slots: np.ndarray, t: np.ndarray | float, coast_time: float
) -> np.ndarray:
    """(M, 2) filter positions at ``t`` (held after ``coast_time`` unseen), m."""
    dt = _horizon(st, slots, t, coast_time)
    kx = st.kx.take(slots, axis=0)  # (M, 2, 2), gathered once
    xy: np.ndarray = kx[:, :, 0] + dt[:, None] * kx[:, :, 1]
    return xy


def predicted_axis(
    st: InstanceStore, slots: np.ndarray, t: np.ndarray | float, coast_time: float
) -> np.ndarray:
    """(M,) the filtered box axis at ``t`` (held after ``coast_time`` unseen), rad."""
    dt = _horizon(st, slots, t, coast_time)
    ky = st.ky.take(slots, axis=0)[:, 0]  # (M, 2) axis, rate
    return wrap_angles(ky[:, 0] + dt * ky[:, 1])


def heading(
    st: InstanceStore, slots: np.ndarray, t: np.ndarray | float, coast_time: float
) -> np.ndarray:
    """(M,) headings at ``t``: the axis, turned by pi where the direction vote says so
    (never for yaw-symmetric classes), rad in [-pi, pi)."""
    axis = predicted_axis(st, slots, t, coast_time)
    turn = (st.dir_vote[slots] < 0) & ~_SYMMETRIC[st.cls[slots]]
    return wrap_angles(axis + np.pi * turn)


def heading_bins(yaw: np.ndarray, bins: int) -> np.ndarray:
    """(K,) int64 histogram bin of headings ``yaw`` (K,) rad: bin k covers
    [-pi + k 2pi/bins, -pi + (k+1) 2pi/bins)."""
    k = np.floor((wrap_angles(yaw) + np.pi) * (bins / (2 * np.pi))).astype(np.int64)
    out: np.ndarray = np.minimum(np.maximum(k, 0), bins - 1)
    return out


def heading_modes(
    hist: np.ndarray, min_mass: float, min_share: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The modes of heading histograms: the axis (modulo pi) and the front.

    Args:
        hist: (M, B) weights per heading bin (:func:`heading_bins`), B even.
        min_mass, min_share: a mode counts where the histogram holds at least
            ``min_mass`` and its strongest window of three neighbouring bins at least
            ``min_share`` of that (the axis: on the circle folded modulo pi).

    Returns:
        ``axis`` (M,) rad in [-pi/2, pi/2): the weighted circular mean of the strongest
        window modulo pi; ``ok`` (M,) bool where it counts; ``front`` (M,) rad in
        [-pi, pi): the same on the full circle; ``dominance`` (M,): the front window's
        weight over the opposite window's (inf where that is empty; 0 where ``ok`` is
        False), how sure the front is.
    """
    m, b = hist.shape
    half = b // 2
    axis, front = np.zeros(m), np.zeros(m)
    ok, dominance = np.zeros(m, bool), np.zeros(m)
    mass = hist.sum(axis=1)
    rows = (mass >= min_mass).nonzero()[0]
    if not len(rows):
        return axis, ok, front, dominance
    h = hist.take(rows, axis=0)
    r = np.arange(len(rows))
    # the axis: folded bin j holds the headings theta and theta + pi; its doubled angle
    # 2 theta (a full circle again) has its centre at (2 j + 1) 2pi / B
    folded = h[:, :half] + h[:, half:]
    win, k, mean2 = _strongest_window(folded, _circle(half, folded=True))
    axis[rows] = wrap_angles(mean2) / 2
    ok[rows] = win[r, k] >= min_share * mass.take(rows)
    # the front: the strongest window of the full circle against the opposite one
    win, k, front[rows] = _strongest_window(h, _circle(b, folded=False))
    peak, opposite = win[r, k], win[r, (k + half) % b]
    dominance[rows] = np.where(opposite > 0, peak / np.maximum(opposite, 1e-300), np.inf)
    dominance[~ok] = 0.0
    return axis, ok, wrap_angles(front), dominance


@dataclass(frozen=True, eq=False)
class _Circle:
    """A circular histogram's bins, tabulated once per size: (n, 3) int64 neighbours
    i - 1, i, i + 1 (also as (n,) columns ``prev``, ``next``) and the (n,) sine and
    cosine of the bin centres."""

    neighbours: np.ndarray
    prev: np.ndarray
    next: np.ndarray
    sin: np.ndarray
    cos: np.ndarray


_CIRCLES: dict[tuple[int, bool], _Circle] = {}


def _circle(n: int, folded: bool) -> _Circle:
    """The :class:`_Circle` of ``n`` bins: centres -pi + (i + 1/2) 2pi / n (the full
    circle of headings) or, ``folded``, (2 i + 1) 2pi / (2 n) (the doubled angles of
    the headings modulo pi), rad; cached."""
    key = (n, folded)
    if key not in _CIRCLES:
        i = np.arange(n)
        centres = (
            (2 * i + 1) * (2 * np.pi / (2 * n)) if folded else -np.pi + (i + 0.5) * (2 * np.pi / n)
        )
        nb = np.stack([(i - 1) % n, i, (i + 1) % n], axis=1)
        _CIRCLES[key] = _Circle(
            nb, nb[:, 0].copy(), nb[:, 2].copy(), np.sin(centres), np.cos(centres)
        )
    return _CIRCLES[key]


def _strongest_window(h: np.ndarray, circle: _Circle) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Circular histograms ``h`` (n, B) on the bins of ``circle``: the three-bin window
    sums (n, B), the strongest window's middle bin (n,) and its weighted circular mean
    (n,) rad."""
    win = h.take(circle.prev, axis=1)  # (h[i - 1] + h[i]) + h[i + 1], summed in place
    win += h
    win += h.take(circle.next, axis=1)
    k = win.argmax(axis=1)
    idx = circle.neighbours.take(k, axis=0)  # (n, 3)
    wk = h.reshape(-1).take(idx + (np.arange(len(h)) * h.shape[1])[:, None])
    mean = np.arctan2((wk * circle.sin.take(idx)).sum(1), (wk * circle.cos.take(idx)).sum(1))
    return win, k, mean


_TURN_CLIP, _TURN_QUARTER = 0.6, 1.2
"""The turn test clips axis deviations to +-0.6 rad and leaves out those beyond 1.2 rad
(about a quarter turn: a box turned by pi/2 is no turn)."""

_MAP_FRAME, _TRAVEL_FRAME, _NO_FRAME = 0, 1, -1
"""Frames of a heading histogram (``InstanceStore.hist_frame``): headings in the map
frame (standing), relative to the direction of travel (moving, ``yaw.travel_histogram``),
none (moving and facing its travel: the motion heading serves, the histogram is empty)."""


class StateEstimator:
    """Fuses matched detections into the instances' filters, heading and footprint."""

    def __init__(self, store: InstanceStore, config: MappingConfig) -> None:
        self.store, self.config = store, config
        k = config.kalman
        self.q = np.array([k.accel_noise[g] for g in _GROUPS])
        self.q_min = np.array([k.accel_noise_min[g] for g in _GROUPS])
        self.q_yaw = np.array([k.yaw_accel_noise[g] for g in _GROUPS])
        self.motion = np.isin(np.array(CLASS_NAMES), config.yaw.motion_classes)

    # ---------------------------------------------------------------------------------
    def set_class_noise(self, slots: np.ndarray) -> None:
        """The process noise of ``slots`` from their (new) class."""
        st = self.store
        cls = st.cls[slots]
        st.q[slots], st.q_min[slots], st.q_yaw[slots] = (
            self.q[cls],
            self.q_min[cls],
            self.q_yaw[cls],
        )
        st.nis[slots] = 2.0  # the expected NIS of a 2-D innovation

    def init(self, slots: np.ndarray, xy: np.ndarray, yaw: np.ndarray, t: np.ndarray) -> None:
        """Start the filters of new instances at a detection."""
        st, k = self.store, self.config.kalman
        self.set_class_noise(slots)
        st.kx[slots, :, 0], st.kx[slots, :, 1] = xy, 0.0
        st.meas_xy[slots] = xy
        st.kP[slots] = cv_init(len(slots), k.pos_sigma**2, k.init_vel_sigma**2)
        st.ky[slots, 0, 0], st.ky[slots, 0, 1] = yaw, 0.0
        st.patch_yaw[slots] = yaw
        st.yP[slots] = cv_init(len(slots), k.yaw_sigma**2, 1.0)
        st.dir_vote[slots] = 0.0
        st.yaw_r[slots] = k.yaw_sigma**2
        st.t_state[slots] = t

    def place_robot(self, slot: int, pose: tuple[float, float, float], restart: bool) -> None:
        """(Re)start a reporting robot's filters at its own pose."""
        st, k = self.store, self.config.kalman
        if restart:
            st.kx[slot, :, 0], st.kx[slot, :, 1] = pose[:2], 0.0
            st.meas_xy[slot] = pose[:2]
            st.kP[slot] = cv_init(1, k.robot_pos_sigma**2, k.init_vel_sigma**2)[0]
            st.ky[slot, 0] = (pose[2], 0.0)
            st.yP[slot] = cv_init(1, k.robot_yaw_sigma**2, 1.0)[0]
        st.dir_vote[slot] = 1e6  # a robot's own heading is never turned

    def robot_update(self, slots: np.ndarray, t: np.ndarray, pose: np.ndarray) -> None:
        """Fuse robots' own poses (F, 3) at stamps ``t`` (distinct slots)."""
        st, k = self.store, self.config.kalman
        t_state = st.t_state[slots]
        if len(slots) <= _FEW_ROBOTS:
            self._robot_update_few(slots, t, pose, t_state)
            return
        dt = np.maximum(t - t_state, 0.0)
        kx, kp = cv_predict(st.kx.take(slots, axis=0), st.kP.take(slots, axis=0), dt, st.q[slots])
        st.kx[slots], st.kP[slots] = cv_update(kx, kp, pose[:, :2], k.robot_pos_sigma**2)
        st.meas_xy[slots] = pose[:, :2]
        ky, yp = cv_predict(
            st.ky.take(slots, axis=0), st.yP.take(slots, axis=0), dt, st.q_yaw[slots]
        )
        st.ky[slots], st.yP[slots] = cv_update(ky, yp, pose[:, 2:], k.robot_yaw_sigma**2, wrap=True)
        st.t_state[slots] = st.last_seen[slots] = np.maximum(t_state, t)

    def _robot_update_few(
        self, slots: np.ndarray, t: np.ndarray, pose: np.ndarray, t_state: np.ndarray
    ) -> None:
        """:meth:`robot_update` of a few robots, filter by filter (:func:`cv_step`)."""
        st, k = self.store, self.config.kalman
        r_pos, r_yaw = k.robot_pos_sigma**2, k.robot_yaw_sigma**2
        kx, kp, ky, yp = (a.take(slots, axis=0).tolist() for a in (st.kx, st.kP, st.ky, st.yP))
        q, q_yaw = st.q[slots].tolist(), st.q_yaw[slots].tolist()
        for i, (ti, t0, (x, y, yaw)) in enumerate(
            zip(t.tolist(), t_state.tolist(), pose.tolist(), strict=True)
        ):
            dt = max(ti - t0, 0.0)
            kx[i], kp[i] = cv_step(kx[i], kp[i], dt, q[i], [x, y], r_pos)
            ky[i], yp[i] = cv_step(ky[i], yp[i], dt, q_yaw[i], [yaw], r_yaw, wrap=True)
        st.kx[slots], st.kP[slots], st.ky[slots], st.yP[slots] = kx, kp, ky, yp
        st.meas_xy[slots] = pose[:, :2]
        st.t_state[slots] = st.last_seen[slots] = np.maximum(t_state, t)

    # ---------------------------------------------------------------------------------
    def unswap(
        self,
        cls: np.ndarray,
        w: np.ndarray,
        l: np.ndarray,  # noqa: E741
        yaw: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Boxes turned by pi/2 (w / l order against their class's) turned back.

        Returns (w, l, yaw, swapped) as new arrays.
        """
        d = l - w
        swapped = (
            _SWAPPABLE[cls]  # clearly elongated classes only
            & (np.abs(d) > 0.05)
            & (np.sign(d) != _ELONG_SIGN[cls])
        )
        if not self.config.yaw.fix_swaps:
            swapped[:] = False
        if not np.count_nonzero(swapped):  # the usual case (yaw + 0 is yaw)
            return w.copy(), l.copy(), wrap_angles(yaw), swapped
        return (
            np.where(swapped, l, w),
            np.where(swapped, w, l),
            wrap_angles(yaw + np.pi / 2 * swapped),
            swapped,
        )

    def seen(self, slots: np.ndarray, t: np.ndarray, stats: Counter[str]) -> None:
        """Instances ``slots`` (K,) were seen at ``t`` (K,) s without a measurement of
        their state (a part of each: :func:`~coopmap.mapping.association.part_of_instance`):
        their last sighting moves on and their filters hold (no prediction across it: a
        standing instance seen only by a part does not coast on a stale velocity)."""
        if not len(slots):
            return
        st = self.store
        np.maximum.at(st.last_seen, slots, t)
        np.maximum.at(st.t_state, slots, t)
        stats["parts"] += len(slots)

    def update(
        self,
        slots: np.ndarray,
        t: np.ndarray,
        xy: np.ndarray,
        yaw: np.ndarray,
        w: np.ndarray,
        l: np.ndarray,  # noqa: E741
        score: np.ndarray,
        stats: Counter[str],
        shape_axis: tuple[np.ndarray, np.ndarray] | None = None,
        yaw_conf: np.ndarray | None = None,
        pos_weight: np.ndarray | None = None,
    ) -> None:
        """Fuse K detections (map frame) into instances ``slots`` (K,), several per slot
        allowed: one score-weighted measurement per instance.

        ``pos_weight``: (K,) what each detection weighs in the position filter instead of
        ``score`` (``Detections.pos_weight``: a box cut by its view's border; None:
        ``score``) unless its instance moved within ``edge_still_time``: the position of
        those takes ``score``.

        ``yaw_conf``: (K,) the detector's direction confidence in [0, 1]
        (``Boxes.yaw_conf``; None: 1); a detection's direction vote is its score times
        ``yaw_conf ** yaw.direction_confidence_power``.

        ``shape_axis``: (K,) axis (rad, modulo pi) and (K,) validity per row, from the
        instances' patch shapes (:meth:`~coopmap.mapping.occupancy.Occupancy.shape_axes`);
        where valid it replaces the detections' axis as the heading measurement of a
        standing instance.
        """
        if not len(slots):
            return
        cfg, st = self.config, self.store
        cls = st.cls[slots]
        w, l, yaw, swapped = self.unswap(cls, w, l, yaw)  # noqa: E741
        swaps = int(np.count_nonzero(swapped))
        stats["swaps_fixed"] += swaps
        axis = predicted_axis(st, slots, t, cfg.heading_coast_time)
        sym = _SYMMETRIC[cls]
        behind = st.dir_vote[slots] < 0
        ahead = np.where(behind, -1.0, 1.0)  # heading = axis (+1) or + pi
        d = wrap_angles(yaw - axis - np.pi * (behind & ~sym))  # against the heading
        # a jump beyond flip_threshold is the network's 180-degree flip (always modulo pi
        # for symmetric classes); smaller ones are real turns, taken as they are
        v = st.kx[:, :, 1].take(slots, axis=0)  # (K, 2) velocities, m/s
        speed = np.hypot(v[:, 0], v[:, 1])
        still = self._standing(slots, speed)
        threshold = np.where(still, cfg.yaw.still_flip_threshold, cfg.yaw.flip_threshold)
        flip = np.abs(d) > np.where(sym, np.pi / 2, threshold)
        flips = int(np.count_nonzero(flip))
        stats["flips_fixed"] += flips
        rel, direction = d, ahead  # the detection's axis relative to the prediction, its vote
        if flips:  # for the direction of the axis
            rel, direction = np.where(flip, fold_angles(d), d), np.where(flip, -ahead, ahead)
        power = cfg.yaw.direction_confidence_power
        conf_w = None
        if yaw_conf is not None and power:
            conf_w = yaw_conf if power == 1 else yaw_conf**power
            direction = direction * conf_w

        uslots, inv = unique_slots(slots, st.capacity)
        n = len(uslots)
        # all score-weighted sums per instance in one bincount: (n, 8) columns
        # t, x, y, w, l, score, rel, 1 (filled in place: cheaper than np.column_stack)
        values = np.empty((len(t), len(_SUM_COLUMNS)))
        values[:, 0], values[:, 1:3], values[:, 3], values[:, 4] = t, xy, w, l
        values[:, 5], values[:, 6], values[:, 7] = score, rel, 1.0
        values *= score[:, None]
        ncol = values.shape[1]
        sums = np.bincount(
            (inv[:, None] * ncol + _SUM_COLUMNS).ravel(),
            weights=values.ravel(),
            minlength=n * ncol,
        ).reshape(n, ncol)
        wsum = sums[:, -1]
        mean = sums[:, :-1] / np.maximum(wsum, 1e-12)[:, None]
        m = _Measurement(
            t=mean[:, 0],
            xy=mean[:, 1:3],
            yaw=np.zeros(0),
            w=mean[:, 3],
            l=mean[:, 4],
            score=mean[:, 5],
            # a box turned back by pi/2 could have been turned either way: no direction vote
            vote=np.bincount(
                inv,
                weights=score * direction * ~swapped if swaps else score * direction,
                minlength=n,
            ),
            weight=wsum,
            pos_weight=wsum,
            shape=_NO_ANGLES,
            mode=_NO_ANGLES,
            front=_NO_ANGLES,
        )
        moved = np.where(still, st.moved_at[slots], t)
        st.moved_at[slots] = moved
        if pos_weight is not None:  # the cut boxes of one that moves or just stopped may be
            # all that shows its motion: no less weight (NaN: never moved, parked)
            pos_weight = np.where(t - moved < cfg.edge_still_time, score, pos_weight)
        if pos_weight is not None and np.count_nonzero(pos_weight != score):
            # the position: weighted by what the detections tell of the centre
            pw = np.bincount(inv, weights=pos_weight, minlength=n)
            px = np.bincount(inv, weights=pos_weight * xy[:, 0], minlength=n)
            py = np.bincount(inv, weights=pos_weight * xy[:, 1], minlength=n)
            safe = np.maximum(pw, 1e-12)
            m.xy = np.stack([px / safe, py / safe], axis=1)
            m.pos_weight = pw
        first = np.zeros(len(uslots), np.int64)
        first[inv[::-1]] = np.arange(len(inv))[::-1]
        if cfg.yaw.still_histogram:  # each detection's heading, weighted like its vote
            b = st.yaw_bins
            hw = score if conf_w is None else score * conf_w
            if swaps:
                hw = hw * ~swapped
            frame = np.where(still, _MAP_FRAME, _NO_FRAME)
            if cfg.yaw.travel_histogram:
                # the heading relative to the (predicted) direction of travel
                vel_std = np.sqrt(np.maximum(st.kP[:, 1, 1].take(slots), 0.0))
                travel = ~still & ~self.motion[cls] & (vel_std < 0.5 * speed)
                if np.count_nonzero(travel):
                    frame = np.where(travel, _TRAVEL_FRAME, frame)
                    yaw = np.where(travel, yaw - np.arctan2(v[:, 1], v[:, 0]), yaw)
            m.hist = np.bincount(
                inv * b + heading_bins(yaw, b), weights=hw, minlength=n * b
            ).reshape(n, b)
            m.hist_frame = frame[first]
        m.yaw = axis[first] + mean[:, 6]  # the predicted axis per instance + the innovation
        if shape_axis is not None:
            m.shape, m.shape_ok = shape_axis[0][first], shape_axis[1][first]
        self._fuse(uslots, m, stats)

    def _fuse(self, s: np.ndarray, m: _Measurement, stats: Counter[str]) -> None:
        """Fuse one measurement per instance ``s`` (distinct): re-identification,
        position, heading, direction, footprint and confidence."""
        cfg, st = self.config, self.store
        last_seen = st.last_seen[s]
        lost = (m.t - last_seen) > cfg.reid_timeout
        if np.count_nonzero(lost):
            self._restart_lost(s, lost, m, stats)
        t_state = st.t_state[s]  # (after the restarts)
        dt = coast_dt(last_seen, t_state, m.t, cfg.coast_time)  # (restarts keep last_seen)
        velocity, vel_var = self._fuse_position(s, dt, m)
        cls = st.cls[s]
        age = np.maximum(m.t - t_state, 0.0)  # s since the filters' last update
        if m.hist is not None:
            self._heading_histogram(s, cls, age, velocity, m)
        dt_yaw = coast_dt(last_seen, t_state, m.t, cfg.heading_coast_time)
        self._fuse_heading(s, cls, dt_yaw, velocity, vel_var, m, stats)
        forget = np.exp(-age / cfg.yaw.direction_memory)
        cap = cfg.yaw.direction_cap  # (np.clip with non-zero bounds, without its overhead)
        vote = np.minimum(np.maximum(st.dir_vote[s] * forget + m.vote, -cap), cap)
        if m.front_ok is not None and np.count_nonzero(m.front_ok):
            # the histogram's clear front sets the direction along the filtered axis
            behind = np.abs(wrap_angles(m.front - st.ky[:, 0, 0].take(s))) > np.pi / 2
            strength = np.maximum(np.abs(vote), 1.0)
            vote = np.where(m.front_ok, np.where(behind, -strength, strength), vote)
            stats["mode_front"] += int(np.count_nonzero(m.front_ok))
        st.dir_vote[s] = np.where(_SYMMETRIC[cls], 0.0, vote)
        a, b = cfg.dims_alpha, cfg.confidence_alpha
        st.w[s] = (1 - a) * st.w[s] + a * m.w
        st.l[s] = (1 - a) * st.l[s] + a * m.l
        st.conf[s] = (1 - b) * st.conf[s] + b * m.score
        st.t_state[s] = np.maximum(t_state, m.t)
        st.last_seen[s] = np.maximum(last_seen, m.t)

    def _heading_histogram(
        self, s: np.ndarray, cls: np.ndarray, age: np.ndarray, v: np.ndarray, m: _Measurement
    ) -> None:
        """Fold the measurement's headings into the histograms of instances ``s``
        (forgotten with ``yaw.histogram_memory`` over ``age`` (M,) s since their last
        update, cleared while moving faster than ``patch.follow_speed``); ``m.mode`` /
        ``m.mode_ok`` are the standing ones' axis modes where clear, ``m.front`` /
        ``m.front_ok`` their fronts where clear."""
        st, ycfg = self.store, self.config.yaw
        assert m.hist is not None and m.hist_frame is not None
        frame = m.hist_frame
        forget = np.exp(-age / ycfg.histogram_memory)
        # a histogram in another frame than this measurement's starts again
        forget = np.where(st.hist_frame[s] == frame, forget, 0.0)
        hist = st.yaw_hist.take(s, axis=0) * forget[:, None] + m.hist
        no_frame = frame == _NO_FRAME
        if np.count_nonzero(no_frame):  # a moving object may be turning: the filter follows it
            hist[no_frame] = 0.0
        st.yaw_hist[s], st.hist_frame[s] = hist, frame
        axis, ok, front, dominance = heading_modes(
            hist, ycfg.histogram_min_mass, ycfg.histogram_min_share
        )
        travel = frame == _TRAVEL_FRAME
        if np.count_nonzero(travel):  # back from the direction of travel to the map frame
            h = np.where(travel, np.arctan2(v[:, 1], v[:, 0]), 0.0)
            axis, front = wrap_angles(axis + h), wrap_angles(front + h)
        # the axis: the mode modulo pi (front and back views of it agree on it); the
        # front where the full circle's mode clearly out-weighs the opposite one
        m.mode, m.mode_ok = axis, ok & ~no_frame
        ratio = ycfg.histogram_direction_ratio
        if ratio is not None:
            m.front = front
            m.front_ok = m.mode_ok & ~_SYMMETRIC[cls] & (dominance >= ratio)

    def _restart_lost(
        self, s: np.ndarray, lost: np.ndarray, m: _Measurement, stats: Counter[str]
    ) -> None:
        """Re-identified instances (unseen > ``reid_timeout``): same id, filters restarted
        at the measurement, the direction they had kept with its vote forgotten over the
        time unseen (as if voted on meanwhile: one that turned round out of sight is
        turned back by a few detections; ``m`` is updated in place)."""
        cfg, st, k = self.config, self.store, self.config.kalman
        r = s[lost]
        forget = np.exp(-(m.t[lost] - st.last_seen[r]) / cfg.yaw.direction_memory)
        behind = np.where(st.dir_vote[r] < 0, -1.0, 1.0)  # the heading was the axis + pi
        old = heading(st, r, m.t[lost], cfg.heading_coast_time)
        st.kx[r, :, 0], st.kx[r, :, 1] = m.xy[lost], 0.0
        st.kP[r] = cv_init(len(r), k.pos_sigma**2, k.init_vel_sigma**2)
        axis = old + fold_angles(m.yaw[lost] - old)  # keep the direction it had
        st.ky[r, 0, 0], st.ky[r, 0, 1] = wrap_angles(axis), 0.0
        st.yP[r] = cv_init(len(r), k.yaw_sigma**2, 1.0)
        sym = _SYMMETRIC[st.cls[r]]
        st.dir_vote[r] = np.where(sym, 0.0, np.maximum(np.abs(st.dir_vote[r]) * forget, 0.1))
        st.t_state[r] = m.t[lost]
        st.yaw_hist[r] = 0.0  # it may have been turned while nobody saw it
        st.turn_axis[r], st.turn_mean[r], st.turn_msq[r], st.turn_weight[r] = np.nan, 0, 0, 0
        st.moved_at[r] = np.nan
        m.yaw = m.yaw.copy()
        m.yaw[lost] = axis
        m.vote = m.vote.copy()  # this measurement's vote, along the restarted axis
        m.vote[lost] *= behind
        stats["reidentified"] += len(r)

    def _fuse_position(
        self, s: np.ndarray, dt: np.ndarray, m: _Measurement
    ) -> tuple[np.ndarray, np.ndarray]:
        """The position filter, its process noise adapted to the innovations (q_min at
        constant velocity, up to q when manoeuvring; with ``kalman.nis_instant`` also to
        this update's own innovation). Returns the updated (M, 2)
        velocities, m/s, and (M,) velocity variances, m^2/s^2."""
        st, k = self.store, self.config.kalman
        r_pos = k.pos_sigma**2 / np.maximum(m.pos_weight, 1e-3)
        nis_old, q_min, q_max = st.nis[s], st.q_min[s], st.q[s]
        kx_old, kp_old = st.kx.take(s, axis=0), st.kP.take(s, axis=0)
        lam = np.minimum(np.maximum((nis_old - k.nis_low) / (k.nis_high - k.nis_low), 0.0), 1.0)
        q = q_min * (q_max / q_min) ** lam
        # the innovation and its NIS from the predicted position and its variance alone
        # (the predicted state does not depend on q; the full prediction follows once q
        # is settled)
        innov = m.xy - (kx_old[:, :, 0] + dt[:, None] * kx_old[:, :, 1])
        sq = innov**2
        nis = (sq[:, 0] + sq[:, 1]) / (cv_predicted_variance(kp_old, dt, q) + r_pos)
        nis_avg = (1 - k.nis_alpha) * nis_old + k.nis_alpha * nis
        st.nis[s] = nis_avg
        if k.nis_instant is not None:  # a sudden manoeuvre (a turn-around): q at once
            jump = np.where(nis > k.nis_instant, nis, nis_avg)
            lam_now = np.minimum(
                np.maximum((np.maximum(nis_avg, jump) - k.nis_low) / (k.nis_high - k.nis_low), 0.0),
                1.0,
            )
            up = lam_now > lam
            if np.count_nonzero(up):
                q = np.where(up, q_min * (q_max / q_min) ** lam_now, q)
        kx, kp = cv_predict(kx_old, kp_old, dt, q)
        kx, kp = cv_update(kx, kp, m.xy, r_pos)
        st.kx[s], st.kP[s] = kx, kp
        st.meas_xy[s] = m.xy
        return kx[:, :, 1], kp[:, 1, 1]

    def _fuse_heading(
        self,
        s: np.ndarray,
        cls: np.ndarray,
        dt: np.ndarray,
        v: np.ndarray,
        vel_var: np.ndarray,
        m: _Measurement,
        stats: Counter[str],
    ) -> None:
        """The heading filter: the detections' axis, its noise learnt from its innovations
        (a noisy network weighs less); a standing elongated instance's patch shape
        instead where valid; fused with the motion for classes that move forwards.
        ``cls``: (M,) the instances' classes; ``v`` (M, 2) and ``vel_var`` (M,): their
        updated velocities and velocity variances (:meth:`_fuse_position`)."""
        st, k, ycfg = self.store, self.config.kalman, self.config.yaw
        speed = np.hypot(v[:, 0], v[:, 1])
        # a standing instance turns slowly: its heading filter averages the network's noise
        q_yaw = st.q_yaw[s]
        still = self._standing(s, speed)
        if ycfg.still_accel_noise is not None:
            q_yaw = np.where(still, np.minimum(q_yaw, ycfg.still_accel_noise), q_yaw)
        if ycfg.moving_accel_noise is not None:  # a moving object turns like a robot
            q_yaw = np.where(still, q_yaw, np.maximum(q_yaw, ycfg.moving_accel_noise))
        ky, yp = cv_predict(st.ky.take(s, axis=0), st.yP.take(s, axis=0), dt, q_yaw)
        if ycfg.turn_ratio is not None:
            self._turn_test(s, m.yaw, stats)
        res = fold_angles(m.yaw - ky[:, 0, 0])
        small = np.abs(res) < 0.6  # larger innovations are turns, not noise
        yaw_r = st.yaw_r[s]
        new_r = (1 - ycfg.noise_alpha) * yaw_r + ycfg.noise_alpha * res**2
        yaw_r = np.where(small, new_r, yaw_r)
        st.yaw_r[s] = yaw_r
        r_yaw = np.maximum(k.yaw_sigma**2 / np.maximum(m.weight, 1e-3), yaw_r)
        yaw = m.yaw
        shape_ok = m.shape_ok
        shaped = 0 if shape_ok is None else int(np.count_nonzero(shape_ok))
        if m.mode_ok is not None and np.count_nonzero(m.mode_ok):
            # the mode of many views, not the latest detections, is the axis measurement
            r_mode = np.full(len(s), ycfg.histogram_sigma**2)
            mode_ok = m.mode_ok
            if m.hist_frame is not None:  # the velocity's direction is measured too
                travel = m.hist_frame == _TRAVEL_FRAME
                r_mode[travel] += ycfg.motion_sigma**2
                # relative to the travel only where the detections are the noisier
                mode_ok = mode_ok & (~travel | (yaw_r > r_mode))
            pred = ky[:, 0, 0]
            yaw = np.where(mode_ok, pred + fold_angles(m.mode - pred), yaw)
            r_yaw = np.where(mode_ok, r_mode, r_yaw)
            stats["mode_axis"] += int(np.count_nonzero(mode_ok))
        if shape_ok is not None and shaped:  # the patch's axis is the more precise
            pred = ky[:, 0, 0]
            yaw = np.where(shape_ok, pred + fold_angles(m.shape - pred), yaw)
            r_yaw = np.where(shape_ok, ycfg.shape_sigma**2, r_yaw)
            stats["shape_heading"] += shaped
        vel_std = np.sqrt(np.maximum(vel_var, 0.0))
        moving = self.motion[cls] & (speed > ycfg.motion_speed) & (vel_std < 0.5 * speed)
        # the motion heading is used where the detections' axis is the noisier of the two
        # and agrees with it (modulo pi): a velocity far off the axis lags a turn
        moving &= yaw_r > ycfg.motion_sigma**2
        if np.count_nonzero(moving):
            h = np.arctan2(v[:, 1], v[:, 0])  # the motion's heading
            agree = fold_angles(yaw - h) ** 2 <= ycfg.motion_gate**2 * (
                r_yaw + ycfg.motion_sigma**2
            )
            limit = ycfg.motion_gate_time
            if limit is not None:  # a turn ends; a lasting disagreement is the network's
                since = st.gated_since[s]
                since = np.where(moving & ~agree, np.fmin(since, m.t), np.nan)
                st.gated_since[s] = since
                agree |= m.t - since > limit  # (False where since is NaN)
            moving &= agree
        elif ycfg.motion_gate_time is not None:
            st.gated_since[s] = np.nan
        n_moving = int(np.count_nonzero(moving))
        if n_moving:
            yaw, r_yaw = self._motion_heading(s, moving, ky, yp, h, yaw, r_yaw, m)
            stats["motion_heading"] += n_moving
        st.ky[s], st.yP[s] = cv_update(ky, yp, yaw[:, None], r_yaw, wrap=True)

    def _standing(self, slots: np.ndarray, speed: np.ndarray) -> np.ndarray:
        """(K,) bool: instances ``slots`` (K,) at ``speed`` (K,) m/s that stand (no faster
        than ``patch.follow_speed``) and do not turn on the spot: they turn slowly."""
        slow = speed <= self.config.patch.follow_speed
        standing: np.ndarray = slow & ~self.store.turning[slots]
        return standing

    def _turn_test(self, s: np.ndarray, axis: np.ndarray, stats: Counter[str]) -> None:
        """Update the turn test of instances ``s`` (M,) with their detections' ``axis``
        (M,) rad: ``turning`` where the axis keeps to one side of its running mean."""
        st, ycfg = self.store, self.config.yaw
        alpha = ycfg.turn_alpha
        ref = st.turn_axis[s]
        new = np.isnan(ref)
        ref = np.where(new, axis, ref)
        dev = fold_angles(axis - ref)
        a = np.where(np.abs(dev) < _TURN_QUARTER, alpha, 0.0)  # a box turned by pi/2 is no turn
        dev = np.minimum(np.maximum(dev, -_TURN_CLIP), _TURN_CLIP)
        mean = (1 - a) * st.turn_mean[s] + a * dev
        msq = (1 - a) * st.turn_msq[s] + a * dev**2
        weight = (1 - a) * st.turn_weight[s] + a  # 1 - (1 - a)^n after n updates
        st.turn_axis[s] = wrap_angles(ref + a * dev)
        st.turn_mean[s], st.turn_msq[s], st.turn_weight[s] = mean, msq, weight
        rms = np.sqrt(np.maximum(msq, self.config.kalman.yaw_sigma**2))
        # (not before the means hold about 2 / alpha updates: a new track has no axis yet)
        settled = weight >= 1.0 - (1.0 - alpha) ** (2.0 / alpha)
        turning = settled & (np.abs(mean) >= ycfg.turn_ratio * rms)
        st.turning[s] = turning
        stats["turning"] += int(np.count_nonzero(turning))

    def _motion_heading(
        self,
        s: np.ndarray,
        moving: np.ndarray,
        ky: np.ndarray,
        yp: np.ndarray,
        h: np.ndarray,
        yaw: np.ndarray,
        r_yaw: np.ndarray,
        m: _Measurement,
    ) -> tuple[np.ndarray, np.ndarray]:
        """The heading of ``moving`` instances from their velocity's direction ``h`` (M,)
        rad, fused with the detections' axis by precision; ``ky`` / ``yp`` (predicted) and the direction
        votes are turned in place. Returns the measurement (yaw, r_yaw)."""
        st, ycfg = self.store, self.config.yaw
        # the axis becomes the heading (direction +), measured unfolded
        turn = moving & (st.dir_vote[s] < 0)
        ky[turn, 0, 0] = wrap_angles(ky[turn, 0, 0] + np.pi)
        st.dir_vote[s[turn]] = -st.dir_vote[s[turn]]
        about = moving & (np.abs(wrap_angles(h - ky[:, 0, 0])) > np.pi / 2)  # it turned round
        if np.count_nonzero(about):  # restart the heading filter on the motion
            ky[about, 0, 0], ky[about, 0, 1] = h[about], 0.0
            yp[about] = cv_init(int(about.sum()), ycfg.motion_sigma**2, 1.0)
        pred = ky[:, 0, 0]
        # the detections' axis and the motion heading, fused by their precisions
        w_det, w_mot = 1.0 / r_yaw, 1.0 / ycfg.motion_sigma**2
        near = h + fold_angles(yaw - h)  # the detections' axis, the branch nearer the motion
        both = (w_det * wrap_angles(near - pred) + w_mot * wrap_angles(h - pred)) / (w_det + w_mot)
        m.vote = np.where(moving, ycfg.motion_vote, m.vote)
        return np.where(moving, pred + both, yaw), np.where(moving, 1.0 / (w_det + w_mot), r_yaw)


@dataclass
class _Measurement:
    """One fused measurement per instance (M,): stamp, position (M, 2), axis, w, l, mean
    score, direction vote, sum of scores; the patch-shape axis and its validity."""

    t: np.ndarray
    xy: np.ndarray
    yaw: np.ndarray
    w: np.ndarray
    l: np.ndarray  # noqa: E741
    score: np.ndarray
    vote: np.ndarray
    weight: np.ndarray
    pos_weight: np.ndarray  # (M,) sum of the detections' position weights
    shape: np.ndarray = field(default_factory=lambda: np.zeros(0))
    shape_ok: np.ndarray | None = None
    hist: np.ndarray | None = None  # (M, B) heading-histogram weights of this measurement
    hist_frame: np.ndarray | None = None  # (M,) int64 its frame (_MAP_FRAME...)
    mode: np.ndarray = field(default_factory=lambda: np.zeros(0))
    mode_ok: np.ndarray | None = None
    front: np.ndarray = field(default_factory=lambda: np.zeros(0))
    front_ok: np.ndarray | None = None
