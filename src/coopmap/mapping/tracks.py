"""Track management (steps 1, 4 and the end of Algorithm A1): robots, birth, existence,
confirmation, doubles, deletion.

* the reporting robots are instances placed at their own poses (step 1); a pose that
  jumps faster than ``limits.max_robot_speed`` restarts the robot's filter (warned);
* new instances start from the unmatched, non-double detections (step 4), tentative;
* existence: an instance's log-odds grow with every detection (score-weighted) and
  shrink for every robot that should see it and does not, more when that robot's
  segmentation shows its footprint empty (free-space evidence, see
  :class:`~coopmap.mapping.config.ExistenceConfig`); it is confirmed (painted,
  published) at ``existence.confirm`` and deleted at ``existence.delete``: a removed
  object leaves the map within about a second of being seen empty;
* re-identification after birth: a new instance that, once confirmed, is a lost one
  (its first detections were of another class) takes the lost one's id;
* ``unique_dict``: an instance touched this cycle that doubles another (both seen
  within ``double_detection_dt``, few new pixels; any classes) is merged into the older;
* deletion: tentative instances unseen ``tentative_timeout``, lost moving ones unseen
  ``lost_dynamic_max_age``, any unseen ``max_age``; the reporting robots stay.
"""

from __future__ import annotations

import math
from collections import Counter

import numpy as np

from coopmap.mapping.association import (
    Detections,
    Pairs,
    box_rows,
    close_pairs,
    firsts,
    lost_match,
    new_area_fraction,
    ranks,
)
from coopmap.mapping.class_estimation import ClassEstimator
from coopmap.mapping.config import MappingConfig
from coopmap.mapping.estimation import StateEstimator, predicted_axis
from coopmap.mapping.guard import RateLimitedWarner
from coopmap.mapping.instances import InstanceState, InstanceStore, RobotFrame, slot_set
from coopmap.mapping.occupancy import Sightings

__all__ = ["TrackManager"]

_TRACKED_WITHIN = 0.25  # s: unseen longer than this (but < reid_timeout) is "coasting"


class TrackManager:
    """Birth, existence, confirmation, merging and deletion of the instances."""

    def __init__(
        self,
        store: InstanceStore,
        config: MappingConfig,
        estimator: StateEstimator,
        classes: ClassEstimator,
        stats: Counter[str],
        warner: RateLimitedWarner,
    ) -> None:
        self.store, self.config, self.stats, self.warner = store, config, stats, warner
        self.estimator, self.classes = estimator, classes
        self.robot_slot: dict[str, int] = {}
        self._next_id = 1

    def new_slots(self, n: int) -> np.ndarray:
        slots = self.store.new_slots(n)
        self.store.ids[slots] = np.arange(self._next_id, self._next_id + n)
        self._next_id += n
        return slots

    # step 1 ---------------------------------------------------------------------------
    def place_robots(self, frames: list[RobotFrame]) -> np.ndarray:
        """Put each frame's robot in the table at its reported pose (its base centre,
        :attr:`RobotFrame.base_pose`); (F,) slots."""
        st = self.store
        found = [self._robot_slot(f) for f in frames]
        slots = np.array([slot for slot, _ in found], np.int64)
        cls = np.array([f.robot_class for f in frames], np.int64)
        # (F, 6) stamp, pose (x, y, yaw) and footprint (w, l) of every frame, in one array
        rows = np.array(
            [(f.stamp, *f.base_pose.as_tuple(), *f.robot_dims) for f in frames], np.float64
        )
        stamps, pose = rows[:, 0], rows[:, 1:4]
        st.cls[slots] = cls
        st.w[slots], st.l[slots] = rows[:, 4], rows[:, 5]
        st.cls_votes[slots] = 0.0
        st.cls_votes[slots, cls] = 1.0
        self.estimator.set_class_noise(slots)
        for f, (slot, restart) in zip(frames, found, strict=True):
            if restart:
                self.estimator.place_robot(slot, f.base_pose.as_tuple(), True)
            st.seen_by[slot].add(f.robot)
        st.dir_vote[slots] = 1e6  # a robot's own heading is never turned
        st.conf[slots] = 1.0
        st.exist[slots] = self.config.existence.cap
        if len(set(slots.tolist())) == len(slots):  # one frame per robot (the usual case)
            self.estimator.robot_update(slots, stamps, pose)
            st.hits[slots] += 1
            return slots
        rank = ranks(slots, stamps)
        for k in range(int(rank.max()) + 1):  # a robot with two frames in one step: in order
            sel = rank == k
            self.estimator.robot_update(slots[sel], stamps[sel], pose[sel])
            st.hits[slots[sel]] += 1
        return slots

    def _robot_slot(self, f: RobotFrame) -> tuple[int, bool]:
        """The slot of frame ``f``'s robot (new, adopted or known) and whether its filter
        (re)starts at the frame's pose (new, or its pose jumped: warned)."""
        st, lim = self.store, self.config.limits
        slot = self.robot_slot.get(f.robot)
        if slot is None:
            slot = self._adopt_detected_robot(f)
            if slot is None:
                slot = int(self.new_slots(1)[0])
                st.first_seen[slot] = st.t_state[slot] = f.stamp
            self.robot_slot[f.robot] = slot
            st.is_robot[slot] = st.confirmed[slot] = True
            st.robot[slot] = f.robot
            return slot, True
        dt = max(f.stamp - float(st.t_state[slot]), 1e-3)
        base = f.base_pose
        jump = math.hypot(base.x - st.kx[slot, 0, 0], base.y - st.kx[slot, 1, 0])
        if jump <= lim.max_robot_speed * dt + 0.5:
            return slot, False
        self.stats["pose_jumps"] += 1
        self.warner.warn(
            f"{f.robot}/pose_jump",
            f"map builder: {f.robot}'s pose jumped {jump:.2f} m in {dt:.3f} s "
            f"(limit {lim.max_robot_speed:g} m/s); its filter restarts there",
        )
        return slot, True

    def _adopt_detected_robot(self, frame: RobotFrame) -> int | None:
        """An unnamed instance of the robot's class at its pose (others saw it first)."""
        st = self.store
        act = st.active()
        act = act[~st.is_robot[act] & (st.cls[act] == frame.robot_class)]
        if not len(act):
            return None
        base = frame.base_pose
        d = np.hypot(st.kx[act, 0, 0] - base.x, st.kx[act, 1, 0] - base.y)
        i = int(np.argmin(d))
        return int(act[i]) if d[i] <= sum(frame.robot_dims) / 2 else None

    # step 4 ---------------------------------------------------------------------------
    def birth(self, det: Detections, pairs: Pairs, rows: np.ndarray, group: np.ndarray) -> Pairs:
        """New tentative instances, one per ``group`` of unmatched detections ``rows``
        (the earliest member starts it); all members are returned as pairs."""
        if not len(rows):
            return pairs
        st, ecfg = self.store, self.config.existence
        head = firsts(group, det.stamp[rows] - 1e-9 * det.score[rows])
        h = rows[head]
        s = self.new_slots(len(h))
        # unswap against the detection's own class (the posterior starts from it)
        w, l, yaw, _ = self.estimator.unswap(det.cls[h], det.w[h], det.l[h], det.yaw[h])  # noqa: E741
        st.cls[s], st.w[s], st.l[s], st.conf[s] = det.cls[h], w, l, det.score[h]
        self.estimator.init(s, det.xy[h], yaw, det.stamp[h])
        st.first_seen[s] = st.last_seen[s] = st.t_votes[s] = det.stamp[h]
        st.exist[s] = ecfg.birth
        self.stats["new"] += len(s)
        group_slot = np.empty(int(group.max()) + 1, np.int64)
        group_slot[group[head]] = s
        return Pairs(
            np.concatenate([pairs.rows, rows]),
            np.concatenate([pairs.slots, group_slot[group]]),
            np.concatenate([pairs.init, head]),
        )

    # existence ------------------------------------------------------------------------
    def update_existence(
        self, det: Detections, pairs: Pairs, sightings: Sightings, frames: list[RobotFrame]
    ) -> None:
        """Support from the matched detections, misses and free space from the robots
        that should have seen an instance; confirmation and deletion."""
        st, ecfg = self.store, self.config.existence
        for r, s in zip(det.frame[pairs.rows].tolist(), pairs.slots.tolist(), strict=True):
            st.seen_by[s].add(frames[r].robot)
        obj = ~st.is_robot[pairs.slots]
        slots, rows = pairs.slots[obj], pairs.rows[obj]
        floor = ecfg.score_floor
        support = np.minimum(np.maximum((det.score[rows] - floor) / (1 - floor), 0.0), 1.0)
        np.add.at(st.exist, slots, ecfg.hit * support)  # (score above the floor, in [0, 1])
        np.add.at(st.hits, slots, 1)
        if len(sightings):  # robots that should have seen them (and did not match them)
            loss = ecfg.miss + ecfg.free * ~sightings.support
            np.subtract.at(st.exist, sightings.slot, loss)
            self.stats["misses"] += len(sightings)
            self.stats["free_space"] += len(sightings) - int(np.count_nonzero(sightings.support))
        touched = slot_set(
            np.concatenate([slots, sightings.slot]), st.capacity, st.alive & ~st.is_robot
        )
        exist = np.minimum(np.maximum(st.exist[touched], ecfg.delete), ecfg.cap)  # (np.clip)
        st.exist[touched] = exist
        born = touched[~st.confirmed[touched] & (exist >= ecfg.confirm)]
        st.confirmed[touched] |= exist >= ecfg.confirm
        if len(born) and self.config.association.reid_after_birth:  # a lost one's id
            self._stitch(born)
        gone = touched[(exist <= ecfg.delete) & st.alive[touched]]
        if len(gone):
            self.stats["removed_free_space"] += int(np.count_nonzero(st.confirmed[gone]))
            self.stats["removed"] += len(gone)
            st.remove(gone)

    def _stitch(self, born: np.ndarray) -> None:
        """Instances ``born`` (just confirmed) that are lost ones
        (:func:`~coopmap.mapping.association.lost_match`) take the lost one's id, its
        first sighting and its robots; the lost instance is removed. Confirmation is
        the first time an instance is published, so its own id is never shown."""
        st = self.store
        old = lost_match(st, born, self.config)
        for b, o in zip(born[old >= 0].tolist(), old[old >= 0].tolist(), strict=True):
            st.ids[b] = st.ids[o]
            st.first_seen[b] = min(st.first_seen[b], st.first_seen[o])
            st.seen_by[b] |= st.seen_by[o]
            st.hits[b] += st.hits[o]
            st.remove(np.array([o]))
            self.stats["reidentified_late"] += 1

    # after all sources ----------------------------------------------------------------
    def merge_doubles(self, touched: np.ndarray) -> None:
        """``unique_dict``: an instance touched this cycle that doubles another (both
        seen within ``double_detection_dt``, few new pixels, any classes) is merged into
        the older id; a reporting robot's own instance always survives."""
        if not len(touched):
            return
        cfg, st = self.config, self.store
        touched = touched[st.alive[touched]]
        act = st.active()
        if not len(touched) or not len(act):
            return
        pos = st.kx[:, :, 0]  # (capacity, 2) view
        ray = (st.w[act] + st.l[act]) / 2
        a, b = close_pairs(pos.take(touched, axis=0), pos.take(act, axis=0), float(ray.max()))
        a, b = touched[a], act[b]
        other = a != b  # (an instance is always near itself)
        a, b = a[other], b[other]
        if not len(a):
            return
        cand = ~(st.is_robot[a] & st.is_robot[b])
        cand &= np.abs(st.last_seen[a] - st.last_seen[b]) <= cfg.double_detection_dt
        # half of a box inside another needs the centres within half the longer side
        longest = np.maximum(st.l, st.w)  # (capacity,)
        reach = np.maximum(longest[a], longest[b]) / 2
        cand &= np.hypot(*(pos.take(a, axis=0) - pos.take(b, axis=0)).T) <= reach + 0.05
        a, b = a[cand], b[cand]
        if not len(a):
            return
        # keep the reporting robot, else the confirmed one, else the older id
        rank = st.is_robot * 4 + st.confirmed * 2  # (capacity,)
        score_a = rank[a] + (st.ids[a] < st.ids[b])
        score_b = rank[b] + (st.ids[b] < st.ids[a])
        a_keeps = score_a >= score_b
        keep, drop = np.where(a_keeps, a, b), np.where(a_keeps, b, a)

        both = np.concatenate([drop, keep])  # both boxes (x, y, w, l, axis) at once
        axis = predicted_axis(st, both, st.t_state[both], 0.0)
        box = box_rows(pos.take(both, axis=0), st.w[both], st.l[both], axis)
        n = len(drop)
        dbl = new_area_fraction(box[:n], box[n:]) <= cfg.double_new_fraction
        for k, d in zip(keep[dbl].tolist(), drop[dbl].tolist(), strict=True):
            if not (st.alive[k] and st.alive[d]) or st.is_robot[d]:
                continue
            st.hits[k] += st.hits[d]
            if not st.is_robot[k]:
                st.cls_votes[k] += st.cls_votes[d]
                st.exist[k] = min(max(st.exist[k], st.exist[d]), self.config.existence.cap)
                st.confirmed[k] |= st.confirmed[d]
            st.last_seen[k] = max(st.last_seen[k], st.last_seen[d])
            st.first_seen[k] = min(st.first_seen[k], st.first_seen[d])
            st.seen_by[k] |= st.seen_by[d]
            st.remove(np.array([d]))
            self.stats["merged"] += 1

    def was_moving(self, slots: np.ndarray) -> np.ndarray:
        """(M,) bool: the filter's last velocity exceeds ``paint_lost_speed``."""
        v = self.store.kx[:, :, 1].take(slots, axis=0)
        moving: np.ndarray = np.hypot(v[:, 0], v[:, 1]) > self.config.paint_lost_speed
        return moving

    def remove_old(self, now: float) -> None:
        """Delete tentative instances unseen ``tentative_timeout``, lost moving ones
        unseen ``lost_dynamic_max_age`` and any unseen ``max_age``; the reporting robots
        stay (marked stale)."""
        cfg, st = self.config, self.store
        act = st.active()
        act = act[~st.is_robot[act]]
        unseen = now - st.last_seen[act]
        old = ~st.confirmed[act] & (unseen > cfg.tentative_timeout)
        if cfg.max_age is not None:
            old |= unseen > cfg.max_age
        if cfg.lost_dynamic_max_age is not None:
            old |= (unseen > cfg.lost_dynamic_max_age) & self.was_moving(act)
        n_old = int(np.count_nonzero(old))
        if n_old:
            st.remove(act[old])
            self.stats["removed"] += n_old

    # states ---------------------------------------------------------------------------
    def state_of(self, slot: int, now: float, last_received: dict[str, float]) -> InstanceState:
        st = self.store
        name = st.robot[slot]
        if st.is_robot[slot] and name is not None:
            last = last_received.get(name, float(st.last_seen[slot]))
            return "stale" if now - last > self.config.stale_after else "tracked"
        unseen = now - st.last_seen[slot]
        if unseen > self.config.reid_timeout:
            return "lost" if self.was_moving(np.array([slot]))[0] else "held"
        return "coasting" if unseen > _TRACKED_WITHIN else "tracked"
