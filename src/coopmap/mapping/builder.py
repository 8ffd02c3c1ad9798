"""The centralized multi-robot map builder (the paper's Appendix A, Algorithm A1).

Every cycle (10 Hz) :meth:`MapBuilder.step` takes the robots' buffered frames in stamp
order and runs the paper's algorithm on them:

1. each robot is placed in the instance table from its own pose (robots are instances);
2. detections below ``min_confidence`` are dropped, the rest transformed to the map
   frame, each with its ray ``(w + l) / 2``;
3. each source's detections are matched to the instances within the ray; beyond the
   paper, one optimal assignment per source (scipy's Hungarian solver) over the gated
   pairs instead of the first match. An instance unseen for more than ``reid_timeout``
   is lost: it matches only its own class, within a ray that grows with the time it has
   been gone (re-identification keeps its id);
4. a detection left unmatched is a double detection when it adds few new pixels to an
   instance of its class seen within ``double_detection_dt``; otherwise it starts a new
   instance; detections of one new object by several robots in one cycle start one;
5. matched instances are updated: the class mismatch is resolved by votes and
   confidence, 180-degree yaw flips are fixed (modulo pi for symmetric classes, up to
   a count for the others), and the detections are fused into the instance's
   constant-velocity Kalman filters (beyond the paper: velocities, and tracks carried
   through short occlusions);
6. each matched instance's occupancy is cropped from the source's segmentation into
   the instance's patch, kept in the instance's own frame so that it moves with it.

After all sources, doubled instances are merged into the older id (``unique_dict``),
instances gone for too long are removed, and the map is painted over the static map
(lazily, by :meth:`MapBuilder.render`).

The paper's nested loops (``for source``, ``for detection``, ``for id``) are array
operations over all (detection, instance) pairs of the cycle. What the loops' order
gives is kept: assignment is one-to-one within a source; an instance seen by several
sources in one cycle gets one update from all their detections (their mean position at
their mean stamp, noise variance / n: what sequential updates give for an object moving
at constant velocity); a new object seen by several sources in one cycle gets one id.

Late or out-of-order frames: frames are buffered and applied in stamp order at the
next step whose ``now`` has reached their stamp; a frame not newer than the last
processed frame of its robot is dropped (``stats["dropped_late"]``). A frame older than
an instance's filter time is fused at that time (no retrodiction). A robot that stops
sending is reported "stale" and keeps its last pose; the others go on updating the map.
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass
from typing import Literal

import numpy as np
from scipy.optimize import linear_sum_assignment

from coopmap.classes import CLASS_NAMES, CLASSES, yaw_symmetric_mask
from coopmap.errors import MappingError
from coopmap.geometry import Pose2D
from coopmap.mapping import render as _render
from coopmap.mapping.config import MappingConfig
from coopmap.mapping.instances import Instance, InstanceState, InstanceStore, RobotFrame
from coopmap.mapping.kalman import cv_init, cv_predict, cv_update
from coopmap.mapping.static_map import StaticMap

__all__ = ["MapBuilder", "RenderMode"]

RenderMode = Literal["instance", "semantic", "occupancy"]
_SYMMETRIC = yaw_symmetric_mask()
_GROUPS = np.array([c.group for c in CLASSES])
_TRACKED_WITHIN = 0.25  # s: unseen longer than this (but < reid_timeout) is "coasting"
_DENSE_LIMIT = 4096  # pair searches smaller than this are done densely, larger by KD-tree
_EMPTY = np.zeros(0, np.int64)
_WINDOW_STEPS = np.array(
    [4, 6, 9, 13, 18, 24, 32, 48, 64]
)  # half-window sizes of crop batches, cells


def _wrap(a: np.ndarray) -> np.ndarray:
    return (a + np.pi) % (2 * np.pi) - np.pi


def _close_pairs(a: np.ndarray, b: np.ndarray, radius: float) -> tuple[np.ndarray, np.ndarray]:
    """Index pairs (i, j) with |a_i - b_j| <= radius; a (N, 2), b (M, 2) metres."""
    if not len(a) or not len(b):
        return _EMPTY, _EMPTY
    if len(a) * len(b) <= _DENSE_LIMIT:
        d2 = (a[:, None, 0] - b[None, :, 0]) ** 2 + (a[:, None, 1] - b[None, :, 1]) ** 2
        i, j = np.nonzero(d2 <= radius * radius)
        return i, j
    from scipy.spatial import cKDTree

    m = cKDTree(a).sparse_distance_matrix(cKDTree(b), radius, output_type="ndarray")
    return m["i"].astype(np.int64), m["j"].astype(np.int64)


def _ranks(group: np.ndarray, order_key: np.ndarray) -> np.ndarray:
    """(N,) rank of each item among the items of its group, by ``order_key``."""
    if not len(group):
        return _EMPTY
    order = np.lexsort((order_key, group))
    g = group[order]
    new = np.ones(len(g), bool)
    new[1:] = g[1:] != g[:-1]
    first = np.maximum.accumulate(np.where(new, np.arange(len(g)), 0))
    rank = np.empty(len(group), np.int64)
    rank[order] = np.arange(len(g)) - first
    return rank


def _new_area_fraction(new: np.ndarray, old: np.ndarray) -> np.ndarray:
    """(K,) fraction of each box ``new`` outside box ``old``; both (K, 5) rows
    (x, y, w, l, yaw), map frame (shapely, vectorised)."""
    import shapely

    def polys(b: np.ndarray) -> np.ndarray:
        hl, hw = b[:, 3:4] / 2, b[:, 2:3] / 2
        du = np.hstack([hl, -hl, -hl, hl])
        dv = np.hstack([hw, hw, -hw, -hw])
        c, s = np.cos(b[:, 4:5]), np.sin(b[:, 4:5])
        pts = np.stack(
            [b[:, :1] + c * du - s * dv, b[:, 1:2] + s * du + c * dv], axis=-1
        )  # (K, 4, 2)
        return shapely.polygons(pts)

    pa, pb = polys(new), polys(old)
    area = shapely.area(pa)
    inter = shapely.area(shapely.intersection(pa, pb))
    return np.where(area > 0, 1.0 - inter / np.maximum(area, 1e-12), 0.0)


@dataclass(eq=False)
class _Detections:
    """All detections of a cycle, map frame: (D,) arrays, metres / radians / seconds."""

    cls: np.ndarray
    xy: np.ndarray  # (D, 2)
    yaw: np.ndarray
    w: np.ndarray
    l: np.ndarray  # noqa: E741
    score: np.ndarray
    stamp: np.ndarray
    frame: np.ndarray  # index into the cycle's frames

    @property
    def ray(self) -> np.ndarray:
        return (self.w + self.l) / 2

    def box(self, rows: np.ndarray) -> np.ndarray:
        """(K, 5) (x, y, w, l, yaw)."""
        return np.column_stack([self.xy[rows], self.w[rows], self.l[rows], self.yaw[rows]])

    def __len__(self) -> int:
        return len(self.cls)


@dataclass(eq=False)
class _Pairs:
    """Detection rows matched to instance slots; ``init``: the row created the slot."""

    rows: np.ndarray
    slots: np.ndarray
    init: np.ndarray


class MapBuilder:
    """Fuses many robots' detections and segmentations into one instance table and map.

    Args:
        static_map: the hall's static map; the fused map is painted on its grid.
        config: thresholds (``configs/mapping/default.yaml``); defaults if None.
    """

    def __init__(self, static_map: StaticMap, config: MappingConfig | None = None) -> None:
        self.static_map = static_map
        self.config = config or MappingConfig()
        res = static_map.resolution
        cells = max(3, math.ceil(self.config.patch.size / res))
        self._patch_axis = (np.arange(cells) - (cells - 1) / 2) * res  # (P,) m
        self._store = InstanceStore(cells)
        self._next_id = 1
        self._pending: list[RobotFrame] = []
        self._last_processed: dict[str, float] = {}
        self._last_received: dict[str, float] = {}
        self._robot_slot: dict[str, int] = {}
        self._now = -math.inf
        self._touched = _EMPTY
        self._cycle = 0
        self._labels: np.ndarray | None = None
        self._label_slots = _EMPTY
        kcfg = self.config.kalman
        self._q = np.array([kcfg.accel_noise[g] for g in _GROUPS])
        self._q_min = np.array([kcfg.accel_noise_min[g] for g in _GROUPS])
        self._q_yaw = np.array([kcfg.yaw_accel_noise[g] for g in _GROUPS])
        self.stats: Counter[str] = Counter()

    # ----------------------------------------------------------------------------------
    # input
    def submit(self, frame: RobotFrame) -> None:
        """Buffer one robot frame for the next :meth:`step` (validated here).

        Raises:
            MappingError: the frame is malformed (names the field and value).
        """
        frame.validate()
        if frame.stamp <= self._last_processed.get(frame.robot, -math.inf):
            self.stats["dropped_late"] += 1
            return
        self._last_received[frame.robot] = max(
            frame.stamp, self._last_received.get(frame.robot, -math.inf)
        )
        self._pending.append(frame)

    # ----------------------------------------------------------------------------------
    # Algorithm A1
    def step(self, now: float) -> None:
        """One cycle: apply the buffered frames with stamp <= ``now`` in stamp order."""
        if not math.isfinite(now):
            raise MappingError(f"step(now) needs a finite time, got {now!r}")
        frames = self._due_frames(now)
        self._touched = _EMPTY
        if frames:  # for source in input sources (vectorised over the sources)
            robot_slots = self._place_robots(frames)  # robot pose: first element of each array
            det = self._to_world(frames)  # transform detection poses; ray = (w + l) / 2
            pairs = self._match(det, robot_slots)  # for id in dict: distance <= ray
            pairs = self._add_new_instances(det, pairs)  # add new id if no match found
            self._update_matches(det, pairs)  # fix yaw, class mismatch, re-id, update pose
            self._crop_occupancy(frames, det, pairs)  # update the id's occupancy
            touched = np.zeros(self._store.capacity, bool)
            touched[pairs.slots] = True
            self._touched = np.flatnonzero(touched)
            for r, s in zip(det.frame[pairs.rows].tolist(), pairs.slots.tolist(), strict=True):
                self._store.seen_by[s].add(frames[r].robot)
        self._now = max(self._now, now)
        self._merge_doubles()  # unique_dict
        self._remove_old(self._now)
        self._labels = None  # the map is repainted on demand

    def _due_frames(self, now: float) -> list[RobotFrame]:
        """Buffered frames with stamp <= now, in stamp order; late ones dropped."""
        due = sorted((f for f in self._pending if f.stamp <= now), key=lambda f: (f.stamp, f.robot))
        self._pending = [f for f in self._pending if f.stamp > now]
        out = []
        for f in due:
            if f.stamp <= self._last_processed.get(f.robot, -math.inf):
                self.stats["dropped_late"] += 1
                continue
            self._last_processed[f.robot] = f.stamp
            out.append(f)
        self.stats["frames"] += len(out)
        return out

    # step 1 ---------------------------------------------------------------------------
    def _place_robots(self, frames: list[RobotFrame]) -> np.ndarray:
        """Put each frame's robot in the table at its reported pose; (F,) slots."""
        st, kcfg = self._store, self.config.kalman
        slots = np.empty(len(frames), np.int64)
        for k, f in enumerate(frames):
            slot = self._robot_slot.get(f.robot)
            if slot is None:
                slot = self._adopt_detected_robot(f)
                if slot is None:
                    slot = int(self._new_slots(1)[0])
                    st.first_seen[slot] = st.t_state[slot] = f.stamp
                    st.hits[slot] = 0  # counted below
                st.kx[slot, :, 0], st.kx[slot, :, 1] = (f.pose.x, f.pose.y), 0.0
                st.kP[slot] = cv_init(1, kcfg.robot_pos_sigma**2, kcfg.init_vel_sigma**2)[0]
                st.ky[slot, 0] = (f.pose.yaw, 0.0)
                st.yP[slot] = cv_init(1, kcfg.robot_yaw_sigma**2, 1.0)[0]
                self._robot_slot[f.robot] = slot
                st.is_robot[slot] = st.confirmed[slot] = True
                st.robot[slot] = f.robot
            slots[k] = slot
            st.seen_by[slot].add(f.robot)
        st.cls[slots] = [f.robot_class for f in frames]
        st.w[slots], st.l[slots] = np.array([f.robot_dims for f in frames]).T
        self._set_class_noise(slots)
        st.conf[slots] = 1.0
        stamps = np.array([f.stamp for f in frames])
        pose = np.array([f.pose.as_tuple() for f in frames])  # (F, 3)
        unique = len(set(slots.tolist())) == len(slots)
        rank = np.zeros(len(slots), np.int64) if unique else _ranks(slots, stamps)
        for k in range(int(rank.max()) + 1):  # a robot with two frames in one step: in order
            sel = rank == k
            s, t = slots[sel], stamps[sel]
            dt = np.maximum(t - st.t_state[s], 0.0)
            kx, kp = cv_predict(st.kx[s], st.kP[s], dt, st.q[s])
            st.kx[s], st.kP[s] = cv_update(kx, kp, pose[sel, :2], kcfg.robot_pos_sigma**2)
            ky, yp = cv_predict(st.ky[s], st.yP[s], dt, st.q_yaw[s])
            st.ky[s], st.yP[s] = cv_update(
                ky, yp, pose[sel, 2:], kcfg.robot_yaw_sigma**2, wrap=True
            )
            st.t_state[s] = st.last_seen[s] = np.maximum(st.t_state[s], t)
            st.hits[s] += 1
        return slots

    def _set_class_noise(self, slots: np.ndarray) -> None:
        st = self._store
        cls = st.cls[slots]
        st.q[slots], st.q_min[slots], st.q_yaw[slots] = (
            self._q[cls],
            self._q_min[cls],
            self._q_yaw[cls],
        )
        st.nis[slots] = 2.0  # the expected NIS of a 2-D innovation

    def _adopt_detected_robot(self, frame: RobotFrame) -> int | None:
        """An unnamed instance of the robot's class at its pose (others saw it first)."""
        st = self._store
        act = st.active()
        act = act[~st.is_robot[act] & (st.cls[act] == frame.robot_class)]
        if not len(act):
            return None
        d = np.hypot(st.kx[act, 0, 0] - frame.pose.x, st.kx[act, 1, 0] - frame.pose.y)
        i = int(np.argmin(d))
        return int(act[i]) if d[i] <= sum(frame.robot_dims) / 2 else None

    # step 2 ---------------------------------------------------------------------------
    def _to_world(self, frames: list[RobotFrame]) -> _Detections:
        """All sources' detections above ``min_confidence``, in the map frame."""
        counts = [len(f.detections) for f in frames]
        src = np.repeat(np.arange(len(frames)), counts)
        params = np.concatenate([f.detections.params for f in frames])
        score = np.concatenate([f.detections.score for f in frames]).astype(np.float64)
        cls = np.concatenate([f.detections.cls for f in frames])
        keep = score >= self.config.min_confidence
        self.stats["detections"] += len(score)
        self.stats["low_confidence"] += int(len(score) - keep.sum())
        if not keep.all():
            src, params, score, cls = src[keep], params[keep], score[keep], cls[keep]
        pose = np.array([(*f.pose.as_tuple(), f.stamp) for f in frames])[src]  # (D, 4)
        c, s = np.cos(pose[:, 2]), np.sin(pose[:, 2])
        x, y = params[:, 0], params[:, 1]
        xy = np.column_stack([pose[:, 0] + c * x - s * y, pose[:, 1] + s * x + c * y])
        yaw = _wrap(params[:, 6] + pose[:, 2])
        return _Detections(cls, xy, yaw, params[:, 3], params[:, 4], score, pose[:, 3], src)

    # step 3 ---------------------------------------------------------------------------
    def _predicted_xy(self, slots: np.ndarray, t: np.ndarray | float) -> np.ndarray:
        """(M, 2) filter positions at ``t`` (held after ``coast_time`` unseen)."""
        st = self._store
        horizon = np.minimum(t, st.last_seen[slots] + self.config.coast_time)
        dt = np.maximum(horizon - st.t_state[slots], 0.0)
        return st.kx[slots, :, 0] + dt[:, None] * st.kx[slots, :, 1]

    def _predicted_yaw(self, slots: np.ndarray, t: np.ndarray | float) -> np.ndarray:
        """(M,) filter headings at ``t`` (held after ``coast_time`` unseen), rad."""
        st = self._store
        horizon = np.minimum(t, st.last_seen[slots] + self.config.coast_time)
        dt = np.maximum(horizon - st.t_state[slots], 0.0)
        return _wrap(st.ky[slots, 0, 0] + dt * st.ky[slots, 0, 1])

    def _match(self, det: _Detections, robot_slots: np.ndarray) -> _Pairs:
        """One-to-one matches per source within the gates (Hungarian where contested).

        Gate: the larger of the two rays for the same class (the instance's grown for a
        lost one); ``class_mismatch_gate`` of it for another class (never for lost ones).
        """
        cfg, st = self.config, self._store
        act = st.active()
        if not len(det) or not len(act):
            return _Pairs(_EMPTY, _EMPTY, np.zeros(0, bool))
        t_ref = float(det.stamp.max())
        ray_m = (st.w[act] + st.l[act]) / 2
        unseen = t_ref - st.last_seen[act]
        lost = unseen > cfg.reid_timeout
        # a lost instance's ray grows with the time it has been gone, at its last speed
        # (at least reid_growth), up to reid_max_gate
        speed = np.maximum(np.hypot(st.kx[act, 0, 1], st.kx[act, 1, 1]), cfg.reid_growth)
        grown = np.where(
            lost,
            np.minimum(ray_m + speed * unseen, np.maximum(ray_m, cfg.reid_max_gate)),
            ray_m,
        )
        reach = max(float(det.ray.max()), float(grown.max())) + 0.2  # + motion within a cycle
        i, j = _close_pairs(det.xy, self._predicted_xy(act, t_ref), reach)
        slot = act[j]
        pxy = self._predicted_xy(slot, det.stamp[i])  # at each detection's own stamp
        dist = np.hypot(det.xy[i, 0] - pxy[:, 0], det.xy[i, 1] - pxy[:, 1])
        same = det.cls[i] == st.cls[slot]
        lost_p = (det.stamp[i] - st.last_seen[slot]) > cfg.reid_timeout
        gate = np.maximum(det.ray[i], grown[j])
        ok = np.where(
            same,
            dist <= gate,
            ~lost_p & (dist <= cfg.class_mismatch_gate * np.maximum(det.ray[i], ray_m[j])),
        )
        ok &= slot != robot_slots[det.frame[i]]  # a robot does not detect itself
        i, slot, dist, same, lost_p = i[ok], slot[ok], dist[ok], same[ok], lost_p[ok]
        cost = dist + cfg.class_mismatch_cost * ~same + cfg.lost_cost * lost_p
        # A source whose detections and instances pair up uniquely needs no solver.
        src = det.frame[i]
        row_dup = np.bincount(i)[i] > 1
        key = src * st.capacity + slot
        col_dup = np.bincount(key)[key] > 1
        contested = np.zeros(int(det.frame.max()) + 1, bool)
        contested[src[row_dup | col_dup]] = True
        keep = ~contested[src]
        rows, slots = [i[keep]], [slot[keep]]
        for k in np.flatnonzero(contested).tolist():
            sel = np.flatnonzero(src == k)
            ur, ri = np.unique(i[sel], return_inverse=True)
            uc, ci = np.unique(slot[sel], return_inverse=True)
            dense = np.full((len(ur), len(uc)), np.inf)
            dense[ri, ci] = cost[sel]
            r, c = linear_sum_assignment(np.where(np.isfinite(dense), dense, 1e9))
            good = np.isfinite(dense[r, c])
            rows.append(ur[r[good]])
            slots.append(uc[c[good]])
        r_all, s_all = np.concatenate(rows), np.concatenate(slots)
        self.stats["matched"] += len(r_all)
        return _Pairs(r_all, s_all, np.zeros(len(r_all), bool))

    # step 4 ---------------------------------------------------------------------------
    def _add_new_instances(self, det: _Detections, pairs: _Pairs) -> _Pairs:
        """New instances for the unmatched detections that are not doubles.

        A double adds at most ``double_new_fraction`` new footprint to a same-class
        instance seen within ``double_detection_dt`` (or to a better detection of the
        same new object). The detections of one new object by several sources form one
        cluster and start one instance; all its members are returned as pairs.
        """
        cfg, st = self.config, self._store
        free = np.ones(len(det), bool)
        free[pairs.rows] = False
        u = np.flatnonzero(free)
        if not len(u):
            return pairs
        # doubles of recently seen instances
        act = st.active()
        recent = act[(float(det.stamp.max()) - st.last_seen[act]) <= cfg.double_detection_dt]
        a, b = _close_pairs(det.xy[u], st.kx[recent, :, 0], float(det.ray[u].max()) + 1.5)
        if len(a):
            s = recent[b]
            cand = (det.cls[u[a]] == st.cls[s]) & (
                np.abs(det.stamp[u[a]] - st.last_seen[s]) <= cfg.double_detection_dt
            )
            cand &= np.hypot(*(det.xy[u[a]] - st.kx[s, :, 0]).T) <= np.maximum(
                det.ray[u[a]], (st.w[s] + st.l[s]) / 2
            )
            if cand.any():
                old = np.column_stack(
                    [st.kx[s[cand], :, 0], st.w[s[cand]], st.l[s[cand]], st.ky[s[cand], 0, 0]]
                )
                dbl = _new_area_fraction(det.box(u[a[cand]]), old) <= cfg.double_new_fraction
                drop = np.unique(a[cand][dbl])
                self.stats["doubles"] += len(drop)
                u = np.delete(u, drop)
        if not len(u):
            return pairs
        # one cluster per new object: same class, close in time, overlapping
        from scipy.sparse import coo_matrix
        from scipy.sparse.csgraph import connected_components

        a, b = _close_pairs(det.xy[u], det.xy[u], float(det.ray[u].max()))
        link = (
            (a < b)
            & (det.cls[u[a]] == det.cls[u[b]])
            & (np.abs(det.stamp[u[a]] - det.stamp[u[b]]) <= cfg.double_detection_dt)
        )
        link &= np.hypot(*(det.xy[u[a]] - det.xy[u[b]]).T) <= np.maximum(
            det.ray[u[a]], det.ray[u[b]]
        )
        a, b = a[link], b[link]
        if len(a):
            frac = np.maximum(
                _new_area_fraction(det.box(u[a]), det.box(u[b])),
                _new_area_fraction(det.box(u[b]), det.box(u[a])),
            )
            a, b = a[frac <= cfg.double_new_fraction], b[frac <= cfg.double_new_fraction]
        graph = coo_matrix((np.ones(len(a)), (a, b)), shape=(len(u), len(u)))
        _, comp = connected_components(graph, directed=False)
        # one member per source and cluster (the best one); the earliest member is the head
        best = _ranks(comp * (len(det) + 1) + det.frame[u], -det.score[u]) == 0
        self.stats["doubles"] += int((~best).sum())
        u, comp = u[best], comp[best]
        head = _ranks(comp, det.stamp[u] - 1e-9 * det.score[u]) == 0
        slots = self._add_instances(det, u[head])
        comp_slot = np.empty(comp.max() + 1, np.int64)
        comp_slot[comp[head]] = slots
        return _Pairs(
            np.concatenate([pairs.rows, u]),
            np.concatenate([pairs.slots, comp_slot[comp]]),
            np.concatenate([pairs.init, head]),
        )

    def _new_slots(self, n: int) -> np.ndarray:
        slots = self._store.new_slots(n)
        self._store.ids[slots] = np.arange(self._next_id, self._next_id + n)
        self._next_id += n
        return slots

    def _add_instances(self, det: _Detections, rows: np.ndarray) -> np.ndarray:
        """New instances (tentative until ``min_hits`` sightings) started by ``rows``."""
        cfg, st, kcfg = self.config, self._store, self.config.kalman
        s = self._new_slots(len(rows))
        cls = det.cls[rows]
        st.cls[s], st.w[s], st.l[s], st.conf[s] = cls, det.w[rows], det.l[rows], det.score[rows]
        self._set_class_noise(s)
        st.kx[s, :, 0], st.kx[s, :, 1] = det.xy[rows], 0.0
        st.kP[s] = cv_init(len(s), kcfg.pos_sigma**2, kcfg.init_vel_sigma**2)
        st.ky[s, 0, 0], st.ky[s, 0, 1] = det.yaw[rows], 0.0
        st.yP[s] = cv_init(len(s), kcfg.yaw_sigma**2, 1.0)
        st.t_state[s] = st.first_seen[s] = st.last_seen[s] = det.stamp[rows]
        st.hits[s] = 1
        st.confirmed[s] = cfg.min_hits <= 1
        self.stats["new"] += len(s)
        return s

    # step 5 ---------------------------------------------------------------------------
    def _update_matches(self, det: _Detections, pairs: _Pairs) -> None:
        """Update each matched instance once from all the sources that saw it.

        The class vote is the most confident of its detections; each detection's yaw
        is fixed against the instance's heading; then the detections are fused into one
        measurement (mean position and stamp, circular mean of the fixed yaws, noise
        variance / n), which is exact for two sources seeing a constant-velocity object
        at slightly different times.
        """
        st = self._store
        upd = ~pairs.init & ~st.is_robot[pairs.slots]  # reporting robots keep their own pose
        rows, slots = pairs.rows[upd], pairs.slots[upd]
        if not len(rows):
            return
        best = _ranks(slots, -det.score[rows]) == 0
        self._resolve_class(det, rows[best], slots[best])  # class mismatch
        yaw = self._fix_yaw(det.yaw[rows], slots, det.stamp[rows])  # 180-degree flips
        if np.bincount(slots).max() == 1:  # one source per instance
            same = det.cls[rows] == st.cls[slots]
            self._update_tracks(
                slots,
                det.stamp[rows],
                det.xy[rows],
                yaw,
                det.w[rows],
                det.l[rows],
                det.score[rows],
                same,
                np.ones(len(rows)),
            )
            return
        uslots, inv = np.unique(slots, return_inverse=True)
        n = np.bincount(inv).astype(np.float64)

        def mean(values: np.ndarray, weights: np.ndarray | None = None) -> np.ndarray:
            w = np.ones(len(values)) if weights is None else weights
            return np.bincount(inv, weights=values * w) / np.maximum(
                np.bincount(inv, weights=w), 1e-12
            )

        same = (det.cls[rows] == st.cls[slots]).astype(np.float64)
        xy = np.column_stack([mean(det.xy[rows, 0]), mean(det.xy[rows, 1])])
        fused_yaw = np.arctan2(
            np.bincount(inv, weights=np.sin(yaw)), np.bincount(inv, weights=np.cos(yaw))
        )
        self._update_tracks(
            uslots,
            mean(det.stamp[rows]),
            xy,
            fused_yaw,
            mean(det.w[rows], same),
            mean(det.l[rows], same),
            mean(det.score[rows], same),
            np.bincount(inv, weights=same) > 0,
            n,
        )

    def _resolve_class(self, det: _Detections, rows: np.ndarray, slots: np.ndarray) -> None:
        """Class mismatch: the instance's class changes after ``class_votes`` repeated
        votes, or at once for a vote ``class_switch_margin`` more confident.

        Done before the yaw fix, which depends on the (possibly new) class.
        """
        cfg, st = self.config, self._store
        dcls, score = det.cls[rows], det.score[rows]
        same = dcls == st.cls[slots]
        st.votes[slots[same]] = np.maximum(st.votes[slots[same]] - 1, 0)
        if same.all():
            return
        m_rows, m_slots = rows[~same], slots[~same]
        repeat = st.vote_cls[m_slots] == det.cls[m_rows]
        st.votes[m_slots] = np.where(repeat, st.votes[m_slots] + 1, 1)
        st.vote_cls[m_slots] = det.cls[m_rows]
        switch = (st.votes[m_slots] >= cfg.class_votes) | (
            det.score[m_rows] - st.conf[m_slots] >= cfg.class_switch_margin
        )
        s, r = m_slots[switch], m_rows[switch]
        if len(s):
            st.cls[s] = det.cls[r]
            st.votes[s], st.vote_cls[s], st.flips[s] = 0, -1, 0
            st.conf[s] = det.score[r]
            self._set_class_noise(s)
            st.w[s], st.l[s] = det.w[r], det.l[r]
            st.patch_hits[s] = 0
            st.patch_obs[s] = 0
            st.has_patch[s] = False
            self.stats["class_switches"] += len(s)
        del score

    def _fix_yaw(self, yaw: np.ndarray, slots: np.ndarray, t: np.ndarray) -> np.ndarray:
        """Undo 180-degree flips: always modulo pi for symmetric classes; for the others
        up to ``flip_count`` consecutive flips, after which the new heading is taken."""
        cfg, st = self.config, self._store
        dt = np.maximum(t - st.t_state[slots], 0.0)
        diff = _wrap(yaw - (st.ky[slots, 0, 0] + dt * st.ky[slots, 0, 1]))
        sym = _SYMMETRIC[st.cls[slots]]
        flip_sym = sym & (np.abs(diff) > np.pi / 2)
        big = ~sym & (np.abs(diff) > cfg.flip_threshold)
        undo = big & (st.flips[slots] < cfg.flip_count)
        accept = big & ~undo
        st.flips[slots] = np.where(undo, st.flips[slots] + 1, 0)
        self.stats["flips_fixed"] += int(flip_sym.sum() + undo.sum())
        fixed = _wrap(yaw + np.pi * (flip_sym | undo))
        if accept.any():  # it really turned around: restart the heading filter there
            s = slots[accept]
            st.ky[s, 0, 0], st.ky[s, 0, 1] = fixed[accept], 0.0
            st.yP[s] = cv_init(len(s), cfg.kalman.yaw_sigma**2, 1.0)
        return fixed

    def _update_tracks(
        self,
        slots: np.ndarray,
        t: np.ndarray,
        xy: np.ndarray,
        yaw: np.ndarray,
        w: np.ndarray,
        l: np.ndarray,  # noqa: E741
        score: np.ndarray,
        same: np.ndarray,
        n: np.ndarray,
    ) -> None:
        """Re-identify lost instances and fuse one measurement each into the filters.

        Args: distinct ``slots`` (K,); per slot the measurement's stamp ``t``, position
        ``xy`` (K, 2), fixed ``yaw``, ``w``, ``l``, ``score`` (K,), ``same`` (K,) bool
        (its class is the instance's: dims and confidence follow it) and ``n`` (K,) the
        number of detections fused into it (noise variance / n).
        """
        cfg, st, kcfg = self.config, self._store, self.config.kalman
        lost = (t - st.last_seen[slots]) > cfg.reid_timeout
        if lost.any():  # re-identified: same id, filters restarted at the detection
            s = slots[lost]
            st.kx[s, :, 0], st.kx[s, :, 1] = xy[lost], 0.0
            st.kP[s] = cv_init(len(s), kcfg.pos_sigma**2, kcfg.init_vel_sigma**2)
            st.ky[s, 0, 0], st.ky[s, 0, 1] = yaw[lost], 0.0
            st.yP[s] = cv_init(len(s), kcfg.yaw_sigma**2, 1.0)
            st.t_state[s] = t[lost]
            self.stats["reidentified"] += len(s)
        horizon = np.minimum(t, st.last_seen[slots] + cfg.coast_time)
        dt = np.maximum(horizon - st.t_state[slots], 0.0)
        r = kcfg.pos_sigma**2 / n
        # adaptive process noise: q_min at constant velocity, up to q when manoeuvring
        lam = np.clip((st.nis[slots] - kcfg.nis_low) / (kcfg.nis_high - kcfg.nis_low), 0.0, 1.0)
        q = st.q_min[slots] * (st.q[slots] / st.q_min[slots]) ** lam
        kx, kp = cv_predict(st.kx[slots], st.kP[slots], dt, q)
        innov = xy - kx[:, :, 0]
        nis = (innov**2).sum(axis=1) / (kp[:, 0, 0] + r)
        st.nis[slots] = (1 - kcfg.nis_alpha) * st.nis[slots] + kcfg.nis_alpha * nis
        st.kx[slots], st.kP[slots] = cv_update(kx, kp, xy, r)
        ky, yp = cv_predict(st.ky[slots], st.yP[slots], dt, st.q_yaw[slots])
        st.ky[slots], st.yP[slots] = cv_update(
            ky, yp, yaw[:, None], kcfg.yaw_sigma**2 / n, wrap=True
        )
        a, b = cfg.dims_alpha, cfg.confidence_alpha
        st.w[slots] = np.where(same, (1 - a) * st.w[slots] + a * w, st.w[slots])
        st.l[slots] = np.where(same, (1 - a) * st.l[slots] + a * l, st.l[slots])
        st.conf[slots] = np.where(same, (1 - b) * st.conf[slots] + b * score, st.conf[slots])
        st.t_state[slots] = np.maximum(st.t_state[slots], t)
        st.last_seen[slots] = np.maximum(st.last_seen[slots], t)
        st.hits[slots] += n.astype(np.int64)
        st.confirmed[slots] |= st.hits[slots] >= cfg.min_hits

    # step 6 ---------------------------------------------------------------------------
    def _crop_occupancy(self, frames: list[RobotFrame], det: _Detections, pairs: _Pairs) -> None:
        """Accumulate each matched instance's segmentation pixels into its patch.

        An instance adds one observation per cycle, from one of the sources that saw it
        (they take turns from cycle to cycle, so that all viewpoints reach the patch).
        Its patch cells inside its box (+ margin) are sampled (inverse warping) in that
        source's class map at the instance's filtered pose at the source's stamp: a cell
        is observed when it falls inside the class map, a hit when the class map shows
        the instance's class there. Observed cells' evidence decays by ``patch.decay``
        per observation, so that a patch follows a changing shape. Instances are batched
        by window size, each batch one dense (S, ni, nj) array.
        """
        if not len(pairs.rows):
            return
        self._cycle += 1
        rows, slots = pairs.rows, pairs.slots
        if np.bincount(slots).max() > 1:  # one source per instance this cycle
            one = _ranks(slots, (det.frame[rows] + self._cycle) % len(frames)) == 0
            rows, slots = rows[one], slots[one]
        src = det.frame[rows]
        geo = frames[0].geometry
        if any(f.geometry is not geo and f.geometry != geo for f in frames):  # one by one
            for k in np.unique(src).tolist():
                sel = src == k
                self._crop_batch(
                    frames[k],
                    np.zeros(int(sel.sum()), np.int64),
                    det.stamp[rows[sel]],
                    slots[sel],
                    frames[k].class_map[None],
                )
            return
        maps = (
            frames[0].class_map[None]
            if len(frames) == 1
            else np.stack([f.class_map for f in frames])
        )
        self._crop_batch(frames, src, det.stamp[rows], slots, maps)

    def _crop_batch(
        self,
        frames: list[RobotFrame] | RobotFrame,
        src: np.ndarray,
        stamp: np.ndarray,
        slots: np.ndarray,
        maps: np.ndarray,
    ) -> None:
        """Crop distinct ``slots`` from class maps ``maps`` (F, rows, cols) of ``frames``."""
        st, pcfg = self._store, self.config.patch
        frames = frames if isinstance(frames, list) else [frames]
        geo = frames[0].geometry
        axis, p = self._patch_axis, len(self._patch_axis)
        res, mid = float(axis[1] - axis[0]), (p - 1) // 2
        # the instance's pose in the source's sensor frame, at the source's stamp
        pose = np.array([f.pose.as_tuple() for f in frames])[src]  # (S, 3)
        xy = self._predicted_xy(slots, stamp)
        dx, dy = xy[:, 0] - pose[:, 0], xy[:, 1] - pose[:, 1]
        cr, sr = np.cos(pose[:, 2]), np.sin(pose[:, 2])
        r0 = (cr * dx + sr * dy - geo.min_x) / geo.res_x  # continuous pixel (row, col)
        c0 = (-sr * dx + cr * dy - geo.min_y) / geo.res_y
        yaw = self._predicted_yaw(slots, stamp) - pose[:, 2]
        cy, sy = np.cos(yaw), np.sin(yaw)
        half_l, half_w = st.l[slots] / 2 + pcfg.margin, st.w[slots] / 2 + pcfg.margin
        bi = np.searchsorted(_WINDOW_STEPS, np.ceil(half_l / res))  # window size buckets
        bj = np.searchsorted(_WINDOW_STEPS, np.ceil(half_w / res))
        if (
            len(slots) * (2 * _WINDOW_STEPS[bi.max()] + 1) * (2 * _WINDOW_STEPS[bj.max()] + 1)
            <= 20000
        ):
            bi[:], bj[:] = bi.max(), bj.max()  # few instances: one batch of the largest window
        key = bi * len(_WINDOW_STEPS) + bj
        order = np.argsort(key, kind="stable")
        cuts = np.flatnonzero(np.diff(key[order])) + 1
        hits, seen = st.patch_hits.reshape(-1), st.patch_obs.reshape(-1)
        decay = np.float32(pcfg.decay)
        flat_maps = maps.reshape(-1)
        for k in np.split(order, cuts):  # one dense batch: S instances x ni x nj cells
            hi = min(int(_WINDOW_STEPS[bi[k[0]]]), mid)
            hj = min(int(_WINDOW_STEPS[bj[k[0]]]), mid)
            u = axis[mid - hi : mid + hi + 1]  # (ni,) along the heading, m
            v = axis[mid - hj : mid + hj + 1]  # (nj,) to its left, m
            c, s = cy[k, None], sy[k, None]
            rowf = (r0[k, None] + c * u / geo.res_x)[:, :, None] - (s * v / geo.res_x)[:, None, :]
            colf = (c0[k, None] + s * u / geo.res_y)[:, :, None] + (c * v / geo.res_y)[:, None, :]
            obs = (np.abs(u) <= half_l[k, None])[:, :, None] & (np.abs(v) <= half_w[k, None])[
                :, None, :
            ]
            obs &= (rowf >= 0) & (rowf < geo.rows) & (colf >= 0) & (colf < geo.cols)
            # in the grid, truncation is the floor
            lin = (src[k, None, None] * geo.rows + rowf.astype(np.int32)) * geo.cols + colf.astype(
                np.int32
            )
            hit = flat_maps[np.where(obs, lin, 0)] == (st.cls[slots[k]] + 1)[:, None, None]
            hit &= obs
            base = (slots[k] * p + mid - hi) * p + mid - hj
            flat = (
                base[:, None, None] + (np.arange(2 * hi + 1) * p)[:, None] + np.arange(2 * hj + 1)
            )[obs]
            hits[flat] = hits[flat] * decay + hit[obs]
            seen[flat] = seen[flat] * decay + 1.0
            st.has_patch[slots[k[hit.any(axis=(1, 2))]]] = True

    # after all sources ----------------------------------------------------------------
    def _merge_doubles(self) -> None:
        """``unique_dict``: an instance touched this cycle that doubles another of the
        same class (both seen within ``double_detection_dt``, few new pixels) is merged
        into the older id; a reporting robot's own instance always survives."""
        if not len(self._touched):
            return
        cfg, st = self.config, self._store
        touched = self._touched[st.alive[self._touched]]
        act = st.active()
        ray = (st.w + st.l) / 2
        a, b = _close_pairs(st.kx[touched, :, 0], st.kx[act, :, 0], float(ray[act].max()))
        a, b = touched[a], act[b]
        cand = (a != b) & (st.cls[a] == st.cls[b]) & ~(st.is_robot[a] & st.is_robot[b])
        cand &= np.abs(st.last_seen[a] - st.last_seen[b]) <= cfg.double_detection_dt
        cand &= np.hypot(*(st.kx[a, :, 0] - st.kx[b, :, 0]).T) <= np.maximum(ray[a], ray[b])
        a, b = a[cand], b[cand]
        if not len(a):
            return
        # keep the reporting robot, else the older id
        a_keeps = st.is_robot[a] | (~st.is_robot[b] & (st.ids[a] < st.ids[b]))
        keep, drop = np.where(a_keeps, a, b), np.where(a_keeps, b, a)
        box = lambda k: np.column_stack([st.kx[k, :, 0], st.w[k], st.l[k], st.ky[k, 0, 0]])  # noqa: E731
        dbl = _new_area_fraction(box(drop), box(keep)) <= cfg.double_new_fraction
        for k, d in zip(keep[dbl].tolist(), drop[dbl].tolist(), strict=True):
            if not (st.alive[k] and st.alive[d]):
                continue
            st.hits[k] += st.hits[d]
            st.confirmed[k] |= st.confirmed[d] | (st.hits[k] >= cfg.min_hits)
            st.last_seen[k] = max(st.last_seen[k], st.last_seen[d])
            st.first_seen[k] = min(st.first_seen[k], st.first_seen[d])
            st.seen_by[k] |= st.seen_by[d]
            st.remove(np.array([d]))
            self.stats["merged"] += 1

    def _was_moving(self, slots: np.ndarray) -> np.ndarray:
        """(M,) bool: the filter's last velocity exceeds ``paint_lost_speed``."""
        v = self._store.kx[slots, :, 1]
        return np.hypot(v[:, 0], v[:, 1]) > self.config.paint_lost_speed

    def _remove_old(self, now: float) -> None:
        """Delete tentative instances unseen ``tentative_timeout``, lost ones seen fewer
        than ``keep_min_hits`` times, lost moving ones
        unseen ``lost_dynamic_max_age`` and any unseen ``max_age``; the reporting robots
        stay (marked stale)."""
        cfg, st = self.config, self._store
        act = st.active()
        act = act[~st.is_robot[act]]
        unseen = now - st.last_seen[act]
        old = ~st.confirmed[act] & (unseen > cfg.tentative_timeout)
        old |= (st.hits[act] < cfg.keep_min_hits) & (unseen > cfg.reid_timeout)
        if cfg.max_age is not None:
            old |= unseen > cfg.max_age
        if cfg.lost_dynamic_max_age is not None:
            old |= (unseen > cfg.lost_dynamic_max_age) & self._was_moving(act)
        if old.any():
            st.remove(act[old])
            self.stats["removed"] += int(old.sum())

    # ----------------------------------------------------------------------------------
    # outputs
    def _state_of(self, slot: int, now: float) -> InstanceState:
        st = self._store
        name = st.robot[slot]
        if st.is_robot[slot] and name is not None:
            last = self._last_received.get(name, float(st.last_seen[slot]))
            return "stale" if now - last > self.config.stale_after else "tracked"
        unseen = now - st.last_seen[slot]
        if unseen > self.config.reid_timeout:
            return "lost"
        return "coasting" if unseen > _TRACKED_WITHIN else "tracked"

    @property
    def now(self) -> float:
        """Time of the last :meth:`step`, s (-inf before the first)."""
        return self._now

    @property
    def instances(self) -> list[Instance]:
        """The confirmed instances (reporting robots included), by id, at :attr:`now`.

        Positions are the filters' predictions to ``now`` (held after ``coast_time``
        unseen); a lost instance reports zero velocity.
        """
        st = self._store
        act = st.active()
        act = act[st.confirmed[act]]
        if not len(act):
            return []
        now = self._now if math.isfinite(self._now) else float(st.last_seen[act].max())
        xy = self._predicted_xy(act, now)
        yaw = self._predicted_yaw(act, now)
        out = []
        for k, s in enumerate(act.tolist()):
            state = self._state_of(s, now)
            held = state == "lost"
            out.append(
                Instance(
                    id=int(st.ids[s]),
                    cls=int(st.cls[s]),
                    x=float(xy[k, 0]),
                    y=float(xy[k, 1]),
                    yaw=float(yaw[k]),
                    vx=0.0 if held else float(st.kx[s, 0, 1]),
                    vy=0.0 if held else float(st.kx[s, 1, 1]),
                    w=float(st.w[s]),
                    l=float(st.l[s]),
                    confidence=float(st.conf[s]),
                    last_seen=float(st.last_seen[s]),
                    seen_by=set(st.seen_by[s]),
                    is_robot=bool(st.is_robot[s]),
                    robot=st.robot[s],
                    first_seen=float(st.first_seen[s]),
                    hits=int(st.hits[s]),
                    yaw_rate=0.0 if held else float(st.ky[s, 0, 1]),
                    state=state,
                )
            )
        return out

    def table(self) -> list[dict[str, object]]:
        """The instance table as rows for ``tracks.csv`` (one dict per instance)."""
        return [
            {
                "id": i.id,
                "class": CLASS_NAMES[i.cls],
                "class_id": i.cls,
                "x": round(i.x, 4),
                "y": round(i.y, 4),
                "yaw": round(i.yaw, 4),
                "vx": round(i.vx, 4),
                "vy": round(i.vy, 4),
                "w": round(i.w, 4),
                "l": round(i.l, 4),
                "confidence": round(i.confidence, 4),
                "last_seen": round(i.last_seen, 4),
                "seen_by": ";".join(sorted(i.seen_by)),
                "is_robot": i.is_robot,
                "state": i.state,
                "hits": i.hits,
            }
            for i in self.instances
        ]

    def robot_status(self, now: float) -> dict[str, str]:
        """Per reporting robot: "ok", or "stale" when silent for ``stale_after`` s."""
        return {
            name: "stale" if now - last > self.config.stale_after else "ok"
            for name, last in sorted(self._last_received.items())
        }

    def robot_pose(self, name: str) -> Pose2D:
        """The filtered pose of reporting robot ``name``."""
        slot = self._robot_slot.get(name)
        if slot is None:
            raise MappingError(f"unknown robot {name!r}; known: {sorted(self._robot_slot)}")
        st = self._store
        return Pose2D(float(st.kx[slot, 0, 0]), float(st.kx[slot, 1, 0]), float(st.ky[slot, 0, 0]))

    # map ------------------------------------------------------------------------------
    def labels(self) -> tuple[np.ndarray, np.ndarray]:
        """(rows, cols) int64 owner of each map cell as an index into the returned (M,)
        slots (-1 none). Painted: the confirmed instances, except lost ones last seen
        moving (where they are now is unknown). Cached until the next step."""
        if self._labels is None:
            st, pcfg = self._store, self.config.patch
            act = st.active()
            now = self._now if math.isfinite(self._now) else 0.0
            lost = ~st.is_robot[act] & (now - st.last_seen[act] > self.config.reid_timeout)
            act = act[st.confirmed[act] & ~(lost & self._was_moving(act))]
            xy = self._predicted_xy(act, now) if len(act) else np.zeros((0, 2))
            yaw = self._predicted_yaw(act, now)
            obs = st.patch_obs[act]
            ratio = np.where(
                obs >= pcfg.min_observations, st.patch_hits[act] / np.maximum(obs, 1e-6), 0.0
            )
            patch = np.where(ratio >= pcfg.occupied_ratio, ratio, 0.0).astype(np.float32)
            self._labels = _render.paint_instances(
                self.static_map,
                xy,
                yaw,
                st.w[act],
                st.l[act],
                patch,
                st.has_patch[act],
                pcfg.margin,
            )
            self._label_slots = act
        return self._labels, self._label_slots

    def render(self, mode: RenderMode) -> np.ndarray:
        """The fused map on the static map's grid (OccupancyGrid order, row 0 = min y).

        Returns:
            "instance" / "semantic": (rows, cols, 3) uint8 colours (instance palette /
            class palette) over the grey static map; "occupancy": (rows, cols) int8
            OccupancyGrid values (-1 unknown, 0 free, 100 occupied).
        """
        labels, slots = self.labels()
        st = self._store
        if mode == "instance":
            return _render.render_instance(labels, st.ids[slots], self.static_map)
        if mode == "semantic":
            return _render.render_semantic(labels, st.cls[slots], self.static_map)
        if mode == "occupancy":
            return _render.render_occupancy(labels, self.static_map)
        raise MappingError(
            f"unknown render mode {mode!r}; expected instance, semantic or occupancy"
        )

    def semantic_grid(self) -> np.ndarray:
        """(rows, cols) uint8 segmentation values (0 none, class id + 1) on the static
        map's grid, for :func:`coopmap.mapping.metrics.map_scores`."""
        labels, slots = self.labels()
        seg = np.zeros(labels.shape, np.uint8)
        owned = labels >= 0
        seg[owned] = self._store.cls[slots][labels[owned]] + 1
        return seg

    def id_grid(self) -> np.ndarray:
        """(rows, cols) int64 instance id of each map cell (0 none)."""
        labels, slots = self.labels()
        out = np.zeros(labels.shape, np.int64)
        owned = labels >= 0
        out[owned] = self._store.ids[slots][labels[owned]]
        return out
