"""Association (steps 2-4 of Algorithm A1): detections to the map frame, gating, cost,
one-to-one assignment per source, double-detection removal.

* :func:`to_world`: every frame's usable detections above ``min_confidence`` in the map
  frame, with the paper's ray ``(w + l) / 2``; boxes outside the sanity limits and
  (with ``drop_in_static``) boxes centred in a wall or rack are dropped and counted.
* :func:`match`: class-agnostic gating on the instances' predicted positions (a class
  flip of the network never opens a second instance); the cost is the distance plus a
  class term from the instance's class posterior; one optimal assignment per source
  (scipy's Hungarian solver) where the gated pairs are contested. An instance unseen
  for more than ``reid_timeout`` (re-identification) matches only a class its posterior
  holds, within a ray that grows with the time it has been gone.
* :func:`new_detection_groups`: the unmatched detections that add little new footprint
  to a recently seen instance are doubles; the rest are grouped into one new object per
  cluster (the same new object seen by several robots in one cycle starts one instance).

The paper's nested loops (``for source``, ``for detection``, ``for id``) are array
operations over all (detection, instance) pairs of the cycle.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import linear_sum_assignment

from coopmap.classes import CLASSES
from coopmap.geometry import wrap_angles
from coopmap.mapping.class_estimation import class_posterior
from coopmap.mapping.config import MappingConfig
from coopmap.mapping.estimation import coast_dt
from coopmap.mapping.guard import RateLimitedWarner, sane_arrays, sane_detections
from coopmap.mapping.instances import InstanceStore, RobotFrame, unique_slots
from coopmap.mapping.static_map import StaticMap

__all__ = [
    "Detections",
    "Pairs",
    "box_rows",
    "close_pairs",
    "firsts",
    "lost_match",
    "match",
    "new_area_fraction",
    "new_detection_groups",
    "part_of_instance",
    "ranks",
    "to_world",
]

EMPTY = np.zeros(0, np.int64)
_OBJECT = np.array([c.group == "object" for c in CLASSES])  # (14,) moved only by someone
_DENSE_LIMIT = 4096  # pair searches smaller than this are done densely, larger by KD-tree


def close_pairs(a: np.ndarray, b: np.ndarray, radius: float) -> tuple[np.ndarray, np.ndarray]:
    """Index pairs (i, j) with |a_i - b_j| <= radius; a (N, 2), b (M, 2) metres."""
    if not len(a) or not len(b):
        return EMPTY, EMPTY
    if len(a) * len(b) <= _DENSE_LIMIT:
        d2 = (a[:, None, 0] - b[None, :, 0]) ** 2 + (a[:, None, 1] - b[None, :, 1]) ** 2
        i, j = np.nonzero(d2 <= radius * radius)
        return i, j
    from scipy.spatial import cKDTree

    m = cKDTree(a).sparse_distance_matrix(cKDTree(b), radius, output_type="ndarray")
    return m["i"].astype(np.int64), m["j"].astype(np.int64)


def ranks(group: np.ndarray, order_key: np.ndarray) -> np.ndarray:
    """(N,) rank of each item among the items of its group, by ``order_key``."""
    if not len(group):
        return EMPTY
    order = np.lexsort((order_key, group))
    g = group[order]
    new = np.ones(len(g), bool)
    new[1:] = g[1:] != g[:-1]
    first = np.maximum.accumulate(np.where(new, np.arange(len(g)), 0))
    rank = np.empty(len(group), np.int64)
    rank[order] = np.arange(len(g)) - first
    return rank


def firsts(group: np.ndarray, order_key: np.ndarray) -> np.ndarray:
    """(N,) bool: the first item of its group by ``order_key`` (``ranks(...) == 0``)."""
    out = np.zeros(len(group), bool)
    if not len(group):
        return out
    order = np.lexsort((order_key, group))
    g = group[order]
    new = np.empty(len(g), bool)
    new[0] = True
    np.not_equal(g[1:], g[:-1], out=new[1:])
    out[order[new]] = True
    return out


def box_rows(xy: np.ndarray, w: np.ndarray, l: np.ndarray, yaw: np.ndarray) -> np.ndarray:  # noqa: E741
    """(K, 5) float64 rows (x, y, w, l, yaw) of boxes given as (K, 2) centres and (K,)
    sizes and yaws (``np.column_stack``, filled into one preallocated array)."""
    out = np.empty((len(xy), 5))
    out[:, :2] = xy
    out[:, 2] = w
    out[:, 3] = l
    out[:, 4] = yaw
    return out


_UNIT = (np.arange(8) + 0.5) / 8 - 0.5  # 8 x 8 sample points of a unit box


def new_area_fraction(new: np.ndarray, old: np.ndarray) -> np.ndarray:
    """(K,) fraction of each box ``new`` outside box ``old``; both (K, 5) rows
    (x, y, w, l, yaw), map frame. Estimated on 8 x 8 points spread over ``new``
    (within about 1/16 of the exact area fraction), vectorised over the pairs."""
    if not len(new):
        return np.zeros(0)
    u = _UNIT[None, :, None] * new[:, 3, None, None]  # (K, 8, 1) along new's heading
    v = _UNIT[None, None, :] * new[:, 2, None, None]  # (K, 1, 8) to its left
    yaw = np.array([new[:, 4], old[:, 4]])[:, :, None, None]  # (2, K, 1, 1)
    cos, sin = np.cos(yaw), np.sin(yaw)
    c, s, co, so = cos[0], sin[0], cos[1], sin[1]
    dx = new[:, 0, None, None] + c * u - s * v - old[:, 0, None, None]
    dy = new[:, 1, None, None] + s * u + c * v - old[:, 1, None, None]
    inside = np.abs(co * dx + so * dy) <= old[:, 3, None, None] / 2
    inside &= np.abs(-so * dx + co * dy) <= old[:, 2, None, None] / 2
    fraction: np.ndarray = 1.0 - inside.reshape(len(new), -1).sum(axis=1) / inside[0].size
    return fraction


@dataclass(eq=False)
class Detections:
    """All usable detections of a cycle, map frame: (D,) arrays, metres / radians / s.

    ``score`` is the network's (existence and birth use it); ``weight`` is what the
    detection counts in the state and class estimates: its score, times ``edge_weight``
    where its box reaches its region's border (:func:`at_region_edge`); ``pos_weight``
    what it counts in the position filter, where a cut box's centre is known only to
    ``edge_sigma`` (its score times ``(kalman.pos_sigma / edge_sigma)^2``, at most its
    ``weight``).
    """

    cls: np.ndarray
    xy: np.ndarray  # (D, 2)
    yaw: np.ndarray
    w: np.ndarray
    l: np.ndarray  # noqa: E741
    score: np.ndarray
    stamp: np.ndarray
    frame: np.ndarray  # index into the cycle's frames
    yaw_conf: np.ndarray  # (D,) direction confidence in [0, 1] (Boxes.yaw_conf)
    weight: np.ndarray  # (D,) score x edge factor
    pos_weight: np.ndarray  # (D,) score x edge factor of the position filter
    ray: np.ndarray = field(init=False)  # (D,) the paper's matching radius (w + l) / 2, m

    def __post_init__(self) -> None:
        self.ray = (self.w + self.l) / 2

    def box(self, rows: np.ndarray) -> np.ndarray:
        """(K, 5) (x, y, w, l, yaw)."""
        return box_rows(self.xy.take(rows, axis=0), self.w[rows], self.l[rows], self.yaw[rows])

    def __len__(self) -> int:
        return len(self.cls)


@dataclass(eq=False)
class Pairs:
    """Detection rows matched to instance slots; ``init``: the row created the slot."""

    rows: np.ndarray
    slots: np.ndarray
    init: np.ndarray

    @classmethod
    def empty(cls) -> Pairs:
        return cls(EMPTY, EMPTY, np.zeros(0, bool))


def to_world(
    frames: list[RobotFrame],
    cfg: MappingConfig,
    static_map: StaticMap,
    stats: Counter[str],
    warner: RateLimitedWarner,
) -> Detections:
    """All frames' usable detections above ``min_confidence``, in the map frame."""
    counts = [len(f.detections) for f in frames]
    fr = np.repeat(np.arange(len(frames)), counts)
    p = np.concatenate([np.asarray(f.detections.params, np.float64) for f in frames])
    s = np.concatenate([np.asarray(f.detections.score, np.float64) for f in frames])
    c = np.concatenate([np.asarray(f.detections.cls, np.int64) for f in frames])
    q = np.concatenate([np.asarray(f.detections.yaw_conf, np.float64) for f in frames])
    stats["detections"] += len(s)
    keep, _ = sane_arrays(c, p, s, cfg.limits, cap=False)
    if max(counts) > cfg.limits.max_detections:  # the most confident per frame
        keep &= ranks(fr, -np.nan_to_num(s)) < cfg.limits.max_detections
    if np.count_nonzero(keep) < len(keep):
        for k in np.unique(fr[~keep]).tolist():
            f = frames[k]
            _, why = sane_detections(f.detections, cfg.limits)
            for reason, n in why.items():
                stats[f"dropped_{reason}"] += n
                warner.warn(
                    f"{f.robot}/{reason}",
                    f"map builder: dropped {n} detection(s) of {f.robot} at {f.stamp:.3f} s: "
                    f"{reason.replace('_', ' ')} (limits: box {cfg.limits.min_box_size:g}.."
                    f"{cfg.limits.max_box_size:g} m, distance {cfg.limits.max_distance:g} m)",
                )
        p, s, c, q, fr = p[keep], s[keep], c[keep], q[keep], fr[keep]
    keep = s >= cfg.min_confidence
    low = len(s) - int(np.count_nonzero(keep))
    stats["low_confidence"] += low
    if low:
        p, s, c, q, fr = p[keep], s[keep], c[keep], q[keep], fr[keep]
    weight = pos_weight = s
    if (cfg.edge_weight < 1 or cfg.edge_sigma is not None) and len(s):
        cut = at_region_edge(p, frames, fr, cfg.edge_margin)
        n_cut = int(np.count_nonzero(cut))
        if n_cut:
            stats["at_region_edge"] += n_cut
            weight = np.where(cut, s * cfg.edge_weight, s)
            factor = cfg.edge_weight
            if cfg.edge_sigma is not None:
                factor = min(factor, (cfg.kalman.pos_sigma / cfg.edge_sigma) ** 2)
            pos_weight = np.where(cut, s * factor, s)
    pose = np.array([(*f.pose.as_tuple(), f.stamp) for f in frames]).reshape(-1, 4).take(fr, axis=0)
    cs, sn = np.cos(pose[:, 2]), np.sin(pose[:, 2])
    x, y = p[:, 0], p[:, 1]
    xy = np.empty((len(p), 2))
    xy[:, 0] = pose[:, 0] + cs * x - sn * y
    xy[:, 1] = pose[:, 1] + sn * x + cs * y
    yaw = wrap_angles(p[:, 6] + pose[:, 2])
    det = Detections(
        c, xy, yaw, p[:, 3].copy(), p[:, 4].copy(), s, pose[:, 3], fr, q, weight, pos_weight
    )
    if cfg.drop_in_static and len(det):
        inside = _in_static(static_map, det.xy)
        n_inside = int(np.count_nonzero(inside))
        if n_inside:
            stats["in_static_map"] += n_inside
            det = _subset(det, ~inside)
    return det


def at_region_edge(
    params: np.ndarray, frames: list[RobotFrame], frame: np.ndarray, margin: float
) -> np.ndarray:
    """(D,) bool: the footprint of detection ``params[k]`` (D, 7) (sensor frame of
    ``frames[frame[k]]``, m, rad) reaches within ``margin`` m of that frame's BEV region
    border, where the network saw only part of the object: its box is pulled into the
    region and shrunk."""
    g = [f.geometry for f in frames]
    bounds = np.array([(b.min_x, b.min_y, b.max_x, b.max_y) for b in g]).reshape(-1, 4)
    bounds = bounds.take(frame, axis=0)
    lo, hi = bounds[:, :2], bounds[:, 2:]
    c, s = np.abs(np.cos(params[:, 6])), np.abs(np.sin(params[:, 6]))
    half_w, half_l = params[:, 3] / 2, params[:, 4] / 2
    ext = np.empty((len(params), 2))  # the footprint's half extents along x, y
    ext[:, 0] = c * half_l + s * half_w
    ext[:, 1] = s * half_l + c * half_w
    ext += margin
    xy = params[:, :2]
    out = (xy - ext < lo) | (xy + ext > hi)
    cut: np.ndarray = out[:, 0] | out[:, 1]
    return cut


def _in_static(static_map: StaticMap, xy: np.ndarray) -> np.ndarray:
    """(D,) bool: the point lies on an occupied or unknown (inside a wall) cell of the
    static map (outside the map counts as free)."""
    rc = np.floor(static_map.world_to_cell(xy)).astype(np.int64)
    r, c = rc[:, 0], rc[:, 1]
    rows, cols = static_map.shape
    ok = (r >= 0) & (r < rows) & (c >= 0) & (c < cols)
    occ = static_map.occupancy.take(np.where(ok, r * cols + c, 0))  # (outside: masked)
    out: np.ndarray = ok & ((occ >= 50) | (occ < 0))
    return out


def _subset(det: Detections, keep: np.ndarray) -> Detections:
    return Detections(
        det.cls[keep],
        det.xy[keep],
        det.yaw[keep],
        det.w[keep],
        det.l[keep],
        det.score[keep],
        det.stamp[keep],
        det.frame[keep],
        det.yaw_conf[keep],
        det.weight[keep],
        det.pos_weight[keep],
    )


def part_of_instance(
    det: Detections, pairs: Pairs, store: InstanceStore, cfg: MappingConfig
) -> np.ndarray:
    """(P,) bool per pair of ``pairs``: the detection is a part of its instance.

    A part: the instance stands (no faster than ``patch.follow_speed``) and is not a
    robot, the pair is not a birth, the detection's class has a posterior below
    ``association.part_probability`` in the instance, its footprint (w x l) is smaller
    than ``association.part_area_ratio`` times the instance's and its centre lies inside
    the instance's filtered box. The network reports a piece of a large object as a
    small object of another class (the handle of a pallet jack as a trash bin, from
    9 m): fused, its centre and class pull the instance off the object.
    """
    acfg, st = cfg.association, store
    out = np.zeros(len(pairs.rows), bool)
    if acfg.part_area_ratio is None or not len(out):
        return out
    r, s = pairs.rows, pairs.slots
    area = st.w[s] * st.l[s]
    cand = ~pairs.init & ~st.is_robot[s] & (det.w[r] * det.l[r] < acfg.part_area_ratio * area)
    if not np.count_nonzero(cand):
        return out
    r, s = r[cand], s[cand]
    v = st.kx[s, :, 1]
    standing = np.hypot(v[:, 0], v[:, 1]) <= cfg.patch.follow_speed
    d = det.xy[r] - st.kx[s, :, 0]
    yaw = st.ky[s, 0, 0]
    c, n = np.cos(yaw), np.sin(yaw)
    along, across = c * d[:, 0] + n * d[:, 1], -n * d[:, 0] + c * d[:, 1]
    inside = (np.abs(along) <= st.l[s] / 2) & (np.abs(across) <= st.w[s] / 2)
    other = posterior_of(st, s, det.cls[r]) < acfg.part_probability
    out[cand] = standing & inside & other
    return out


def posterior_of(store: InstanceStore, slots: np.ndarray, cls: np.ndarray) -> np.ndarray:
    """(K,) the class posterior of instance ``slots[k]`` for class ``cls[k]``."""
    votes = store.cls_votes
    total = votes.take(slots, axis=0).sum(axis=1)
    out: np.ndarray = votes[slots, cls] / np.maximum(total, 1e-12)
    voted = total > 0
    if np.count_nonzero(voted) < len(voted):  # no votes yet: 1 for its own class
        out = np.where(voted, out, (store.cls[slots] == cls).astype(np.float64))
    return out


def match(
    det: Detections,
    store: InstanceStore,
    robot_slots: np.ndarray,
    cfg: MappingConfig,
    stats: Counter[str],
) -> Pairs:
    """One-to-one matches per source within the class-agnostic gates.

    Gate: ``gate_scale`` x the larger of the two rays around the instance's predicted
    position, its last fused one or its last measurement, whichever is nearest (a
    filter lags a person who turns round on the spot: the detections go on from where
    she was last seen, not from the filter); an instance's ray grows with the
    time it has been unseen, at its last speed (at least ``reid_growth``, for the classes
    that do not move by themselves ``reid_object_growth``; a person who turned round
    during a few missed frames is behind the prediction); a lost instance
    matches only classes its posterior holds with at least ``reid_min_probability``.
    Cost: that distance + ``class_cost`` (1 - posterior of the detection's class) +
    ``lost_cost`` for a lost instance.
    """
    acfg, st = cfg.association, store
    act = st.active()
    if not len(det) or not len(act):
        return Pairs.empty()
    t_ref = float(det.stamp.max())
    ray = det.ray
    # the instances' columns, gathered once: (M, 2, 2) filter, (M,) times
    kx, last_seen, t_state = st.kx.take(act, axis=0), st.last_seen[act], st.t_state[act]
    ray_m = (st.w[act] + st.l[act]) / 2
    # an unseen instance's ray grows with the time it has been gone (an instance seen
    # last cycle: + 0.1 s)
    grown = _grown_ray(kx, ray_m, t_ref - last_seen, st.cls[act], cfg)
    pred = _predicted(kx, last_seen, t_state, t_ref, cfg.coast_time)
    # how far the prediction is from the last fused position and the last measurement, m
    meas = st.meas_xy.take(act, axis=0)
    ahead = np.maximum(np.hypot(*(pred - kx[:, :, 0]).T), np.hypot(*(pred - meas).T))
    reach = acfg.gate_scale * max(float(ray.max()), float(grown.max())) + 0.2
    i, j = close_pairs(det.xy, pred, reach + float(ahead.max()))
    slot = act[j]
    kx_j, last_seen_j, stamp_i = kx.take(j, axis=0), last_seen[j], det.stamp[i]
    pxy = _predicted(kx_j, last_seen_j, t_state[j], stamp_i, cfg.coast_time)  # at each stamp
    # the nearer of the prediction and the last fused position: an object that turned
    # round while unseen is behind its prediction, within its grown ray of where it was
    dist = _anchor_distance(det.xy.take(i, axis=0), pxy, kx_j[:, :, 0], meas.take(j, axis=0))
    post = posterior_of(st, slot, det.cls[i])
    lost_p = (stamp_i - last_seen_j) > cfg.reid_timeout
    gate = acfg.gate_scale * np.maximum(ray[i], grown[j])
    ok = (dist <= gate) & (~lost_p | (post >= acfg.reid_min_probability))
    ok &= slot != robot_slots[det.frame[i]]  # a robot does not detect itself
    i, slot = i[ok], slot[ok]
    penalty = acfg.class_cost * (1.0 - post[ok]) + acfg.lost_cost * lost_p[ok]
    cost = dist[ok] + penalty
    # (x the pair's cost at its gate, or at the instance's own grown ray: see
    # AssociationConfig.unmatched_gate)
    at = gate[ok] if acfg.unmatched_gate == "pair" else acfg.gate_scale * grown[j[ok]]
    limit = acfg.unmatched_factor * (at + penalty)
    r_all, s_all = _assign(i, slot, cost, limit, det.frame[i], len(det), st.capacity)
    stats["matched"] += len(r_all)
    return Pairs(r_all, s_all, np.zeros(len(r_all), bool))


def _anchor_distance(
    xy: np.ndarray, pred: np.ndarray, last: np.ndarray, seen: np.ndarray
) -> np.ndarray:
    """(K,) m from positions ``xy`` ((K, 2) or (2,)) to the nearest of an instance's
    anchors (K, 2): its prediction ``pred``, its last fused position ``last`` and its
    last measurement ``seen`` (an object that turned round while unseen is behind its
    prediction, within its grown ray of where it was)."""
    x, y = xy[..., 0], xy[..., 1]
    dist: np.ndarray = np.minimum(
        np.minimum(
            np.hypot(x - pred[:, 0], y - pred[:, 1]), np.hypot(x - last[:, 0], y - last[:, 1])
        ),
        np.hypot(x - seen[:, 0], y - seen[:, 1]),
    )
    return dist


def _grown_ray(
    kx: np.ndarray, ray: np.ndarray, unseen: np.ndarray, cls: np.ndarray, cfg: MappingConfig
) -> np.ndarray:
    """(M,) the rays ``ray`` (M,) m of instances unseen for ``unseen`` (M,) s, grown at
    their last speed (filters ``kx`` (M, 2, 2)), at least ``reid_growth``, up to
    ``reid_max_gate``; the classes ``cls`` that do not move by themselves grow at least
    ``reid_object_growth`` once lost (unseen beyond ``reid_timeout``)."""
    speed = np.hypot(kx[:, 0, 1], kx[:, 1, 1])
    least = cfg.reid_growth * unseen
    if cfg.reid_object_growth != cfg.reid_growth:
        lost = np.maximum(unseen - cfg.reid_timeout, 0.0)
        slow = cfg.reid_growth * (unseen - lost) + cfg.reid_object_growth * lost
        least = np.where(_OBJECT[cls], slow, least)
    reach = np.maximum(speed * unseen, least)
    grown: np.ndarray = np.minimum(ray + reach, np.maximum(ray, cfg.reid_max_gate))
    return grown


def lost_match(store: InstanceStore, slots: np.ndarray, cfg: MappingConfig) -> np.ndarray:
    """(K,) for each new instance of ``slots`` (K,), the lost instance it is, or -1.

    The re-identification :func:`match` makes for a detection, made for an instance
    born since: a confirmed lost instance (not a robot) last seen before the new one's
    first sighting (the two were never seen at once) and more than ``reid_timeout``
    before its latest, whose grown ray (as in :func:`match`) reaches the new one's
    position and whose class posterior and the new one's agree with a probability of at
    least ``association.reid_min_probability`` (the sum over the classes of the two
    posteriors' product); the cheapest by :func:`match`'s cost. A
    detection of the wrong class (a walker seen as a youBot as she comes out from behind
    something) starts a new instance that a lost one of hers could not take; once her
    class is voted, she is found again.
    """
    st, acfg = store, cfg.association
    out = np.full(len(slots), -1, np.int64)
    act = st.active()
    lost = act[~st.is_robot[act] & st.confirmed[act]]
    if not len(slots) or not len(lost):
        return out
    taken: set[int] = set()
    for k, s in enumerate(slots.tolist()):
        t = float(st.last_seen[s])
        c = lost[
            (st.last_seen[lost] < st.first_seen[s]) & (t - st.last_seen[lost] > cfg.reid_timeout)
        ]
        if not len(c):
            continue
        kx = st.kx.take(c, axis=0)
        ray = (st.w[c] + st.l[c]) / 2
        grown = _grown_ray(kx, ray, t - st.last_seen[c], st.cls[c], cfg)
        pred = _predicted(kx, st.last_seen[c], st.t_state[c], t, cfg.coast_time)
        dist = _anchor_distance(st.kx[s, :, 0], pred, kx[:, :, 0], st.meas_xy.take(c, axis=0))
        # the chance that the two are of one class (the detection's case: a one-hot)
        post = class_posterior(st, c) @ class_posterior(st, np.array([s]))[0]
        gate = acfg.gate_scale * np.maximum((st.w[s] + st.l[s]) / 2, grown)
        ok = (dist <= gate) & (post >= acfg.reid_min_probability)
        ok &= ~np.isin(c, list(taken))
        if not np.count_nonzero(ok):
            continue
        cost = dist + acfg.class_cost * (1.0 - post)
        best = int(c[ok][np.argmin(cost[ok])])
        out[k] = best
        taken.add(best)
    return out


def _predicted(
    kx: np.ndarray, last_seen: np.ndarray, t_state: np.ndarray, t: np.ndarray | float, coast: float
) -> np.ndarray:
    """(M, 2) :func:`~coopmap.mapping.estimation.predicted_xy` from gathered columns:
    filters ``kx`` (M, 2, 2), ``last_seen`` and ``t_state`` (M,) s, at ``t`` s."""
    dt = coast_dt(last_seen, t_state, t, coast)
    xy: np.ndarray = kx[:, :, 0] + dt[:, None] * kx[:, :, 1]
    return xy


def _assign(
    i: np.ndarray,
    slot: np.ndarray,
    cost: np.ndarray,
    limit: np.ndarray,
    src: np.ndarray,
    rows: int,
    capacity: int,
) -> tuple[np.ndarray, np.ndarray]:
    """One optimal assignment per source of the gated (K,) pairs (detection row ``i`` of
    ``rows``, instance ``slot`` of ``capacity``, ``cost``, source ``src``); a source
    whose detections and instances pair up uniquely needs no solver. A detection may stay
    unmatched (it starts a new object or is a double) at the cost of its largest gated
    pair's ``limit`` (``association.unmatched_factor`` x that pair's cost at its gate,
    ``association.unmatched_gate``), so the solver never takes two poor pairs for one good
    one: most matches is not best.
    Returns the matched (rows, slots)."""
    if not len(i):
        return EMPTY, EMPTY
    row_dup = np.bincount(i)[i] > 1
    key = src * capacity + slot
    col_dup = np.bincount(key)[key] > 1
    dup = row_dup | col_dup
    if not np.count_nonzero(dup):
        return i, slot
    contested = np.zeros(int(src.max()) + 1, bool)
    contested[src[dup]] = True
    keep = ~contested[src]
    rows_out, slots_out = [i[keep]], [slot[keep]]
    big = 1e9  # (gated costs are finite, far below it)
    for k in contested.nonzero()[0].tolist():
        sel = (src == k).nonzero()[0]
        ur, ri = unique_slots(i[sel], rows)
        uc, ci = unique_slots(slot[sel], capacity)
        nr, nc = len(ur), len(uc)
        # (nr, nc + nr): the pairs, then one "unmatched" column per detection
        dense = np.full((nr, nc + nr), big)
        dense[ri, ci] = np.where(np.isfinite(cost[sel]), cost[sel], big)
        unmatched = np.zeros(nr)
        np.maximum.at(unmatched, ri, np.where(np.isfinite(limit[sel]), limit[sel], big / 2))
        dense[np.arange(nr), nc + np.arange(nr)] = unmatched + 1e-9  # (a tie: the pair)
        r, c = linear_sum_assignment(dense)
        good = (c < nc) & (dense[r, c] < big)
        rows_out.append(ur[r[good]])
        slots_out.append(uc[c[good]])
    return np.concatenate(rows_out), np.concatenate(slots_out)


def new_detection_groups(
    det: Detections,
    pairs: Pairs,
    store: InstanceStore,
    cfg: MappingConfig,
    stats: Counter[str],
) -> tuple[np.ndarray, np.ndarray]:
    """The unmatched detections that start new objects, grouped.

    A double adds at most ``double_new_fraction`` new footprint to an instance (of any
    class) seen within ``double_detection_dt``, or to a better detection of the same new
    object. The detections of one new object by several sources form one cluster.

    Returns:
        (rows, group) of the kept detections: at most one per source and group (its
        best), ``group`` (K,) int64 cluster index 0..G-1.
    """
    st = store
    free = np.ones(len(det), bool)
    free[pairs.rows] = False
    u = free.nonzero()[0]
    if not len(u):
        return EMPTY, EMPTY
    # doubles of recently seen instances
    act = st.active()
    recent = act[(float(det.stamp.max()) - st.last_seen[act]) <= cfg.double_detection_dt]
    ray = det.ray
    xy_u, pos = det.xy.take(u, axis=0), st.kx[:, :, 0]
    a, b = close_pairs(xy_u, pos.take(recent, axis=0), float(ray[u].max()) + 1.5)
    if len(a):
        s, ua = recent[b], u[a]
        cand = np.abs(det.stamp[ua] - st.last_seen[s]) <= cfg.double_detection_dt
        cand &= np.hypot(*(xy_u.take(a, axis=0) - pos.take(s, axis=0)).T) <= np.maximum(
            ray[ua], (st.w[s] + st.l[s]) / 2
        )
        if np.count_nonzero(cand):
            s, ac = s[cand], a[cand]
            old = box_rows(pos.take(s, axis=0), st.w[s], st.l[s], st.ky[:, 0, 0].take(s))
            dbl = new_area_fraction(det.box(u[ac]), old) <= cfg.double_new_fraction
            drop = np.zeros(len(u), bool)
            drop[ac[dbl]] = True
            stats["doubles"] += int(np.count_nonzero(drop))
            u = u[~drop]
    if not len(u):
        return EMPTY, EMPTY
    if len(u) == 1:
        return u, np.zeros(1, np.int64)
    # one cluster per new object: close in time, overlapping (any class)
    a, b = close_pairs(det.xy[u], det.xy[u], float(ray[u].max()))
    ua, ub = u[a], u[b]
    link = (a < b) & (np.abs(det.stamp[ua] - det.stamp[ub]) <= cfg.double_detection_dt)
    link &= np.hypot(*(det.xy[ua] - det.xy[ub]).T) <= np.maximum(ray[ua], ray[ub])
    a, b = a[link], b[link]
    if len(a):
        frac = np.maximum(
            new_area_fraction(det.box(u[a]), det.box(u[b])),
            new_area_fraction(det.box(u[b]), det.box(u[a])),
        )
        a, b = a[frac <= cfg.double_new_fraction], b[frac <= cfg.double_new_fraction]
    if not len(a):  # every detection its own new object
        return u, np.arange(len(u), dtype=np.int64)
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    graph = coo_matrix((np.ones(len(a)), (a, b)), shape=(len(u), len(u)))
    _, comp = connected_components(graph, directed=False)
    # one member per source and cluster (the best one)
    best = firsts(comp * (len(det) + 1) + det.frame[u], -det.score[u])
    stats["doubles"] += int((~best).sum())
    u, comp = u[best], comp[best]
    _, group = unique_slots(comp, int(comp.max()) + 1)
    return u, group.astype(np.int64)
