"""The centralized multi-robot map builder (the paper's Appendix A, Algorithm A1).

Every cycle (10 Hz) :meth:`MapBuilder.step` takes the robots' buffered frames in stamp
order and runs the paper's algorithm on them, one module per stage:

1. the reporting robots are placed in the instance table from their own poses
   (:mod:`~coopmap.mapping.tracks`);
2. the detections are checked against the sanity limits, dropped below
   ``min_confidence`` and transformed to the map frame, each with its ray
   ``(w + l) / 2`` (:mod:`~coopmap.mapping.association`); a box that reaches the border
   of its robot's BEV region (the network saw part of the object) weighs less in the
   estimates below (``edge_weight``), and its centre is known only to ``edge_sigma``
   in the position filter;
3. they are matched to the instances, class-agnostically, one optimal assignment per
   source; lost instances are re-identified within a growing ray (association);
4. unmatched detections that are not doubles start new, tentative instances (tracks);
5. the class posterior takes the matched detections' score-weighted votes
   (:mod:`~coopmap.mapping.class_estimation`); position, axis, direction and footprint
   are filtered (:mod:`~coopmap.mapping.estimation`); a small box of another class
   inside a standing instance is a part of it: it only counts as a sighting;
6. the matched instances' occupancy patches are cropped from the segmentation, and what
   every robot's segmentation shows where it should see an instance is read as support
   or free space (:mod:`~coopmap.mapping.occupancy`); existence follows (tracks).

After all sources, doubled instances are merged into the older id (``unique_dict``),
instances gone for too long are removed, and the map of the confirmed instances is
painted over the static map (lazily, by :meth:`MapBuilder.render`).

Late or out-of-order frames: frames are buffered and applied in stamp order at the
next step whose ``now`` has reached their stamp; a frame not newer than the last
processed frame of its robot is dropped (``stats["dropped_late"]``). A frame older than
an instance's filter time is fused at that time (no retrodiction). A robot that stops
sending is reported "stale" and keeps its last pose; the others go on updating the map.
When to step is the job of :class:`coopmap.mapping.cycle.CyclePolicy`.

Bad input never raises inside :meth:`~MapBuilder.step`: a malformed frame is refused by
:meth:`~MapBuilder.submit` (MappingError naming the field), detections outside the
sanity limits (``limits``) are dropped and counted, each kind of problem logged at most
once per ``limits.warn_period`` s (:mod:`~coopmap.mapping.guard`).
"""

from __future__ import annotations

import math
from collections import Counter
from typing import Literal

import numpy as np

from coopmap.classes import CLASS_NAMES
from coopmap.errors import MappingError
from coopmap.geometry import Pose2D
from coopmap.mapping import render as _render
from coopmap.mapping import tracks as _tracks
from coopmap.mapping.association import (
    EMPTY,
    Pairs,
    match,
    new_detection_groups,
    part_of_instance,
    to_world,
)
from coopmap.mapping.class_estimation import ClassEstimator
from coopmap.mapping.config import MappingConfig
from coopmap.mapping.estimation import StateEstimator, heading, predicted_xy
from coopmap.mapping.guard import RateLimitedWarner
from coopmap.mapping.instances import Instance, InstanceStore, RobotFrame, slot_set
from coopmap.mapping.occupancy import Occupancy
from coopmap.mapping.static_map import StaticMap

__all__ = ["MapBuilder", "RenderMode"]

RenderMode = Literal["instance", "semantic", "occupancy"]


class MapBuilder:
    """Fuses many robots' detections and segmentations into one instance table and map.

    Args:
        static_map: the hall's static map; the fused map is painted on its grid.
        config: thresholds (``configs/mapping/default.yaml``); defaults if None.
        warner: where warnings about bad input go (default: the ``coopmap.mapping``
            logger, rate-limited by ``limits.warn_period``).
    """

    def __init__(
        self,
        static_map: StaticMap,
        config: MappingConfig | None = None,
        warner: RateLimitedWarner | None = None,
    ) -> None:
        self.static_map = static_map
        self.config = cfg = config or MappingConfig()
        self.stats: Counter[str] = Counter()
        self.warner = warner or RateLimitedWarner(cfg.limits.warn_period)
        res = static_map.resolution
        cells = max(3, math.ceil(cfg.patch.size / res))
        self._store = InstanceStore(cells, yaw_bins=self.config.yaw.histogram_bins)
        self.estimator = StateEstimator(self._store, cfg)
        self.classes = ClassEstimator(self._store, cfg)
        self.tracks = _tracks.TrackManager(
            self._store, cfg, self.estimator, self.classes, self.stats, self.warner
        )
        self.occupancy_model = Occupancy(self._store, cfg, static_map)
        self._pending: list[RobotFrame] = []
        self._last_processed: dict[str, float] = {}
        self._last_received: dict[str, float] = {}
        self._now = -math.inf
        self._labels: np.ndarray | None = None
        self._label_slots = EMPTY

    # ----------------------------------------------------------------------------------
    # input
    def submit(self, frame: RobotFrame) -> bool:
        """Buffer one robot frame for the next :meth:`step` (validated here).

        Returns:
            False when the frame is late (not newer than its robot's last processed
            frame) and was dropped.

        Raises:
            MappingError: the frame is malformed (names the field and value).
        """
        cm = getattr(frame, "class_map", None)
        side = self.config.limits.max_image_side
        if cm is not None and (np.ndim(cm) != 2 or 0 in np.shape(cm) or max(np.shape(cm)) > side):
            raise MappingError(
                f"RobotFrame {frame.robot!r}: class_map shape {np.shape(cm)} must be 2-D, "
                f"non-empty and at most {side} px a side"
            )
        frame.validate()
        if frame.stamp <= self._last_processed.get(frame.robot, -math.inf):
            self.stats["dropped_late"] += 1
            self.warner.warn(
                f"{frame.robot}/late",
                f"map builder: dropped a late frame of {frame.robot} stamped "
                f"{frame.stamp:.3f} s (already fused "
                f"{self._last_processed[frame.robot]:.3f} s)",
            )
            return False
        self._last_received[frame.robot] = max(
            frame.stamp, self._last_received.get(frame.robot, -math.inf)
        )
        self._pending.append(frame)
        return True

    # ----------------------------------------------------------------------------------
    # Algorithm A1
    def step(self, now: float) -> None:
        """One cycle: apply the buffered frames with stamp <= ``now`` in stamp order."""
        if not math.isfinite(now):
            raise MappingError(f"step(now) needs a finite time, got {now!r}")
        cfg, st, stats = self.config, self._store, self.stats
        frames = self._due_frames(now)
        touched = EMPTY
        if frames:  # for source in input sources (vectorised over the sources)
            robots = self.tracks.place_robots(frames)  # robot pose: first element of each array
            det = to_world(frames, cfg, self.static_map, stats, self.warner)  # ray = (w + l) / 2
            pairs = match(det, st, robots, cfg, stats) if len(det) else Pairs.empty()
            if len(det):  # add a new id if no match is found (doubles removed)
                pairs = self.tracks.birth(
                    det, pairs, *new_detection_groups(det, pairs, st, cfg, stats)
                )
            r, s = pairs.rows, pairs.slots
            part = part_of_instance(det, pairs, st, cfg)  # seen, no measurement of it
            whole = ~part
            changed = self.classes.vote(
                s[whole], det.cls[r[whole]], det.weight[r[whole]], det.stamp[r[whole]], stats
            )
            if len(changed):  # class mismatch resolved by votes
                self.estimator.set_class_noise(changed)
            self.estimator.seen(s[part], det.stamp[r[part]], stats)
            upd = ~pairs.init & ~st.is_robot[s] & whole  # fix yaw, re-id, update the pose
            u, v = r[upd], s[upd]
            self.estimator.update(
                v, det.stamp[u], det.xy[u], det.yaw[u], det.w[u], det.l[u], det.weight[u], stats,
                self.occupancy_model.shape_axes(v), det.yaw_conf[u], det.pos_weight[u],
            )  # fmt: skip
            self.occupancy_model.crop(frames, det, pairs)  # update the id's occupancy
            seen = (det.frame[r], s)
            sightings = self.occupancy_model.observe(frames, max(f.stamp for f in frames), seen)
            self.tracks.update_existence(det, pairs, sightings, frames)  # support, free space
            touched = slot_set(s, st.capacity)
        self._now = max(self._now, now)
        self.tracks.merge_doubles(touched)  # unique_dict
        self.tracks.remove_old(self._now)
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

    # ----------------------------------------------------------------------------------
    # outputs
    @property
    def now(self) -> float:
        """Time of the last :meth:`step`, s (-inf before the first)."""
        return self._now

    def _confirmed(self) -> np.ndarray:
        st = self._store
        act = st.active()
        confirmed: np.ndarray = act[st.confirmed[act]]
        return confirmed

    @property
    def instances(self) -> list[Instance]:
        """The confirmed instances (reporting robots included), by id, at :attr:`now`.

        Positions are the filters' predictions to ``now`` (held after ``coast_time``
        unseen, headings after ``heading_coast_time``); a lost or held instance reports
        zero velocity.
        """
        st, cfg = self._store, self.config
        act = self._confirmed()
        if not len(act):
            return []
        now = self._now if math.isfinite(self._now) else float(st.last_seen[act].max())
        xy = predicted_xy(st, act, now, cfg.coast_time)
        yaw = heading(st, act, now, cfg.heading_coast_time)
        prob = self.classes.probability(act)
        exist = 1.0 / (1.0 + np.exp(-st.exist[act]))
        out = []
        for k, s in enumerate(act.tolist()):
            state = self.tracks.state_of(s, now, self._last_received)
            held = state in ("lost", "held")
            robot = bool(st.is_robot[s])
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
                    is_robot=robot,
                    robot=st.robot[s],
                    first_seen=float(st.first_seen[s]),
                    hits=int(st.hits[s]),
                    yaw_rate=0.0 if held else float(st.ky[s, 0, 1]),
                    state=state,
                    existence=1.0 if robot else float(exist[k]),
                    class_probability=1.0 if robot else float(prob[k]),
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
                "existence": round(i.existence, 4),
                "class_probability": round(i.class_probability, 4),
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
        """The filtered pose of reporting robot ``name``'s base centre (its frames' pose
        moved back by their ``sensor_offset``)."""
        slot = self.tracks.robot_slot.get(name)
        if slot is None:
            raise MappingError(f"unknown robot {name!r}; known: {sorted(self.tracks.robot_slot)}")
        st = self._store
        return Pose2D(float(st.kx[slot, 0, 0]), float(st.kx[slot, 1, 0]), float(st.ky[slot, 0, 0]))

    # map ------------------------------------------------------------------------------
    def labels(self) -> tuple[np.ndarray, np.ndarray]:
        """(rows, cols) int64 owner of each map cell as an index into the returned (M,)
        slots (-1 none). Painted: the confirmed instances, except lost ones last seen
        moving (where they are now is unknown). Cached until the next step."""
        if self._labels is None:
            st = self._store
            act = self._confirmed()
            now = self._now if math.isfinite(self._now) else 0.0
            lost = ~st.is_robot[act] & (now - st.last_seen[act] > self.config.reid_timeout)
            act = act[~(lost & self.tracks.was_moving(act))]
            self._labels = self.occupancy_model.labels(act, now)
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
