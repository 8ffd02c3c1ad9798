"""The builder's inputs and its instance table.

:class:`RobotFrame` is one robot's message for one cycle (the paper's PoseArray + Image);
:class:`Instance` is one row of the instance table as the builder hands it out. Inside
the builder the table is kept column-wise in :class:`InstanceStore` (numpy arrays over
slots) so that gating, filtering and painting run vectorised over all instances.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from coopmap.bev.geometry import BEVGeometry
from coopmap.boxes import Boxes
from coopmap.classes import (
    CLASS_NAMES,
    DETECTION_ROBOT_SENSOR_OFFSET,
    NUM_CLASSES,
    NUM_SEG_CLASSES,
    OBSTACLE,
    invalid_seg_values,
)
from coopmap.errors import MappingError
from coopmap.geometry import Pose2D

__all__ = [
    "Instance",
    "InstanceState",
    "InstanceStore",
    "RobotFrame",
    "instances_to_boxes",
    "slot_set",
    "unique_slots",
]

InstanceState = Literal["tracked", "coasting", "held", "lost", "stale"]
"""tracked: seen within ``reid_timeout``... see :class:`Instance`."""

_DEFAULT_GEOMETRY = BEVGeometry().downsampled(4)


def unique_slots(slots: np.ndarray, capacity: int) -> tuple[np.ndarray, np.ndarray]:
    """``np.unique(slots, return_inverse=True)`` for slot indices in [0, capacity): the
    sorted distinct (U,) int64 slots and (K,) int64 inverse, through a mask (no sort)."""
    mask = np.zeros(capacity, bool)
    mask[slots] = True
    uniq = mask.nonzero()[0]
    pos = np.zeros(capacity, np.int64)
    pos[uniq] = np.arange(len(uniq))
    inv: np.ndarray = pos[slots]
    return uniq, inv


def slot_set(slots: np.ndarray, capacity: int, among: np.ndarray | None = None) -> np.ndarray:
    """The sorted distinct (U,) int64 ``slots`` in [0, capacity) (``np.unique``, through
    a mask), only those where the (capacity,) bool ``among`` holds if given."""
    mask = np.zeros(capacity, bool)
    mask[slots] = True
    if among is not None:
        mask &= among
    uniq: np.ndarray = mask.nonzero()[0]
    return uniq


@dataclass(eq=False)
class RobotFrame:
    """One robot's input to the builder for one cycle.

    Attributes:
        robot: the robot's name (its key in the instance table).
        stamp: acquisition time of the scan, s.
        pose: the robot's sensor frame in the map frame (x, y, yaw): the origin of the
            detections and of the rays the free-space test follows.
        detections: boxes in the sensor frame with class and score (z, h unused).
        class_map: (rows, cols) uint8 segmentation values (0 background, id + 1;
            :data:`~coopmap.classes.OBSTACLE` = returns above the floor the network
            calls background, if the source says so) on ``geometry``, sensor frame.
        geometry: the grid of ``class_map`` (default 152 x 152 over x [0, 10), y [-5, 5)).
        robot_class: the robot's own class id (9, rbkairos).
        robot_dims: the robot's footprint (w, l), m.
        sensor_offset: the sensor frame's distance ahead of the robot's base centre
            along its x axis, m; the robot's own instance (its footprint) is placed at
            :attr:`base_pose`, ``sensor_offset`` behind ``pose``.
    """

    robot: str
    stamp: float
    pose: Pose2D
    detections: Boxes
    class_map: np.ndarray
    geometry: BEVGeometry = field(default_factory=lambda: _DEFAULT_GEOMETRY)
    robot_class: int = 9
    robot_dims: tuple[float, float] = (0.67, 0.76)
    sensor_offset: float = DETECTION_ROBOT_SENSOR_OFFSET

    @property
    def base_pose(self) -> Pose2D:
        """The robot's base centre in the map frame (``pose`` moved back by
        ``sensor_offset``): where its footprint is."""
        if not self.sensor_offset:
            return self.pose
        return self.pose @ Pose2D(-self.sensor_offset, 0.0, 0.0)

    def validate(self) -> None:
        """Raise MappingError naming the bad field and value."""
        if not self.robot:
            raise MappingError("RobotFrame.robot must be a non-empty name")
        if not math.isfinite(self.stamp):
            raise MappingError(
                f"RobotFrame {self.robot!r}: stamp must be finite, got {self.stamp!r}"
            )
        if not all(math.isfinite(v) for v in self.pose.as_tuple()):
            raise MappingError(f"RobotFrame {self.robot!r}: pose must be finite, got {self.pose}")
        if self.detections.frame != "sensor":
            raise MappingError(
                f"RobotFrame {self.robot!r}: detections must be in the sensor frame, got {self.detections.frame!r}"
            )
        cm = np.asarray(self.class_map)
        if cm.shape != self.geometry.shape:
            raise MappingError(
                f"RobotFrame {self.robot!r}: class_map shape {cm.shape} != geometry {self.geometry.shape}"
            )
        if cm.dtype != np.uint8:
            if not np.issubdtype(cm.dtype, np.integer):
                raise MappingError(
                    f"RobotFrame {self.robot!r}: class_map must be integer, got {cm.dtype}"
                )
            cm = cm.astype(np.uint8)
        bad = invalid_seg_values(cm)
        if bad.any():
            raise MappingError(
                f"RobotFrame {self.robot!r}: class_map values must be 0..{NUM_SEG_CLASSES - 1} "
                f"or {OBSTACLE} (obstacle), got {int(cm[bad].max())}"
            )
        self.class_map = cm
        if not 0 <= int(self.robot_class) < len(CLASS_NAMES):
            raise MappingError(
                f"RobotFrame {self.robot!r}: robot_class {self.robot_class!r} is not a class id"
            )
        if len(self.robot_dims) != 2 or min(self.robot_dims) <= 0:
            raise MappingError(
                f"RobotFrame {self.robot!r}: robot_dims must be (w, l) > 0, got {self.robot_dims!r}"
            )
        if not math.isfinite(self.sensor_offset) or abs(self.sensor_offset) > max(self.robot_dims):
            raise MappingError(
                f"RobotFrame {self.robot!r}: sensor_offset must be finite and within the "
                f"footprint (|offset| <= {max(self.robot_dims):g} m), got {self.sensor_offset!r}"
            )


@dataclass
class Instance:
    """One row of the instance table, map frame.

    Attributes:
        id: instance id (>= 1, never reused).
        cls: class id.
        x, y: centre, m. yaw: heading, rad in [-pi, pi).
        vx, vy: velocity, m/s. yaw_rate: rad/s.
        w, l: footprint across / along the heading, m.
        confidence: running average of the matched detections' scores (1 for a robot's
            own pose).
        last_seen: stamp of the last detection (or own pose report), s.
        first_seen: stamp of the first one, s.
        seen_by: names of the robots that detected it (a robot's own name for its pose).
        is_robot: the instance is a detection robot placed by its own pose.
        robot: that robot's name, else None.
        hits: number of detections fused into it.
        state: "tracked" (seen within ``reid_timeout``), "coasting" (within the filter's
            ``coast_time``, predicted), "held" (a standing object unseen for longer than
            ``reid_timeout``, kept where it stands), "lost" (a moving one, waiting for
            re-identification, position unknown), "stale" (a robot that stopped reporting).
        existence: the existence probability in (0, 1) (1 for a reporting robot).
        class_probability: the class posterior's probability of ``cls``.
    """

    id: int
    cls: int
    x: float
    y: float
    yaw: float
    vx: float
    vy: float
    w: float
    l: float  # noqa: E741
    confidence: float
    last_seen: float
    seen_by: set[str]
    is_robot: bool
    robot: str | None = None
    first_seen: float = 0.0
    hits: int = 0
    yaw_rate: float = 0.0
    state: InstanceState = "tracked"
    existence: float = 1.0
    class_probability: float = 1.0

    @property
    def class_name(self) -> str:
        return CLASS_NAMES[self.cls]

    @property
    def ray(self) -> float:
        """The paper's matching radius (w + l) / 2, m."""
        return (self.w + self.l) / 2

    @property
    def speed(self) -> float:
        """|v|, m/s."""
        return math.hypot(self.vx, self.vy)


def instances_to_boxes(instances: list[Instance], z: float = 0.0, h: float = 1.0) -> Boxes:
    """The instances as map-frame :class:`Boxes` (ids set, score = confidence)."""
    if not instances:
        return Boxes.empty(frame="map")
    params = np.array([[i.x, i.y, z, i.w, i.l, h, i.yaw] for i in instances])
    return Boxes(
        np.array([i.cls for i in instances]),
        params,
        np.array([i.confidence for i in instances]),
        np.array([i.id for i in instances]),
        frame="map",
    )


class InstanceStore:
    """The instance table, column-wise over ``capacity`` slots (grown by doubling).

            Position filter ``kx`` (N, 2, 2): axis (x, y) x (position, velocity), shared
            covariance ``kP`` (N, 2, 2); heading filter ``ky`` (N, 1, 2) (yaw, yaw rate) with
            ``yP`` (N, 2, 2); the heading filter tracks the box's axis (modulo pi) and
            ``dir_vote`` the direction along it (> 0: the axis as filtered, < 0: turned by pi).
            Class votes ``cls_votes`` (N, 14) (decayed to ``t_votes``), existence log-odds
            ``exist``, ``yaw_r`` the running mean squared axis innovation of the detections,
            ``yaw_hist`` (N, B) an instance's histogram of detection headings (bin k
            covers [-pi + k 2pi/B, -pi + (k+1) 2pi/B)) in the frame ``hist_frame`` (0: the map's,
        1: relative to the direction of travel, -1: none, empty), ``gated_since`` (N,) s since when its motion heading has been outside the gate
    (``yaw.motion_gate_time``; NaN: not gated), ``moved_at`` (N,) s the last update at which it moved (faster than ``patch.follow_speed``; NaN: never), ``turn_axis`` (N,) the running mean of the detections' axis, rad (NaN: none yet),
    ``turn_mean`` / ``turn_msq`` (N,) that of the detections' axis about it and its mean square,
    rad / rad^2, ``turn_weight`` (N,) the weight they hold, and ``turning`` (N,) bool the turn test's verdict (``yaw.turn_ratio``), ``meas_xy`` (N, 2) the last fused
            measurement's position, m (where the object was seen, ahead of a filter that lags). Occupancy patch evidence ``patch_hits`` / ``patch_obs``
            (N, P, P) float32 in the instance's own frame: patch row i, column j is the cell at
            u = (i - (P-1)/2) res along the heading, v = (j - (P-1)/2) res to its left.
    """

    def __init__(self, patch_cells: int, capacity: int = 64, yaw_bins: int = 36) -> None:
        self.patch_cells = patch_cells
        self.yaw_bins = yaw_bins
        self.capacity = 0
        self.seen_by: list[set[str]] = []
        self.robot: list[str | None] = []
        self._active: np.ndarray | None = None
        self._alloc(capacity)

    _FLOAT = (
        "t_state",
        "w",
        "l",
        "conf",
        "last_seen",
        "first_seen",
        "q",
        "q_min",
        "q_yaw",
        "nis",
        "exist",
        "dir_vote",
        "t_votes",
        "yaw_r",
        "patch_yaw",
        "gated_since",
        "moved_at",
        "turn_axis",
        "turn_mean",
        "turn_msq",
        "turn_weight",
    )
    _INT = ("ids", "cls", "hits", "hist_frame")
    _BOOL = ("alive", "is_robot", "has_patch", "confirmed", "turning")

    def _alloc(self, capacity: int) -> None:
        old = self.capacity
        p = self.patch_cells

        def grow(name: str, shape: tuple[int, ...], dtype: type, fill: float = 0) -> None:
            arr: np.ndarray = np.full((capacity, *shape), fill, dtype)
            if old:
                arr[:old] = getattr(self, name)
            setattr(self, name, arr)

        for name in self._FLOAT:
            grow(name, (), np.float64)
        for name in self._INT:
            grow(name, (), np.int64)
        for name in self._BOOL:
            grow(name, (), np.bool_)
        grow("kx", (2, 2), np.float64)
        grow("kP", (2, 2), np.float64)
        grow("ky", (1, 2), np.float64)
        grow("yP", (2, 2), np.float64)
        grow("cls_votes", (NUM_CLASSES,), np.float64)
        grow("yaw_hist", (self.yaw_bins,), np.float64)
        grow("meas_xy", (2,), np.float64)
        grow("patch_hits", (p, p), np.float32)
        grow("patch_obs", (p, p), np.float32)
        self.seen_by.extend(set() for _ in range(capacity - old))
        self.robot.extend(None for _ in range(capacity - old))
        self.capacity = capacity

    # declared for type checkers; created in _alloc
    t_state: np.ndarray
    w: np.ndarray
    l: np.ndarray  # noqa: E741
    conf: np.ndarray
    last_seen: np.ndarray
    first_seen: np.ndarray
    q: np.ndarray
    q_min: np.ndarray
    nis: np.ndarray
    q_yaw: np.ndarray
    exist: np.ndarray
    dir_vote: np.ndarray
    t_votes: np.ndarray
    yaw_r: np.ndarray
    patch_yaw: np.ndarray
    gated_since: np.ndarray
    moved_at: np.ndarray
    turn_axis: np.ndarray
    turn_mean: np.ndarray
    turn_msq: np.ndarray
    turn_weight: np.ndarray
    turning: np.ndarray
    ids: np.ndarray
    cls: np.ndarray
    hits: np.ndarray
    hist_frame: np.ndarray
    cls_votes: np.ndarray
    yaw_hist: np.ndarray
    meas_xy: np.ndarray
    alive: np.ndarray
    is_robot: np.ndarray
    has_patch: np.ndarray
    confirmed: np.ndarray
    kx: np.ndarray
    kP: np.ndarray
    ky: np.ndarray
    yP: np.ndarray
    patch_hits: np.ndarray
    patch_obs: np.ndarray

    def new_slots(self, n: int) -> np.ndarray:
        """(n,) int64 free slots (growing the arrays if needed), cleared and alive."""
        free = (~self.alive).nonzero()[0]
        if len(free) < n:
            self._alloc(max(2 * self.capacity, self.capacity + n))
            free = (~self.alive).nonzero()[0]
        slots = free[:n]
        for name in (*self._FLOAT, *self._INT, *self._BOOL):
            getattr(self, name)[slots] = 0
        for name in (
            "kx",
            "kP",
            "ky",
            "yP",
            "cls_votes",
            "yaw_hist",
            "meas_xy",
            "patch_hits",
            "patch_obs",
        ):
            getattr(self, name)[slots] = 0
        self.gated_since[slots] = self.moved_at[slots] = np.nan
        self.turn_axis[slots] = np.nan
        self.alive[slots] = True
        for s in slots.tolist():
            self.seen_by[s] = set()
            self.robot[s] = None
        self._active = None
        return slots

    def remove(self, slots: np.ndarray) -> None:
        """Free ``slots``."""
        self.alive[slots] = False
        self._active = None

    def active(self) -> np.ndarray:
        """(M,) int64 slots in use, in id order (cached; do not modify)."""
        if self._active is None:
            slots = self.alive.nonzero()[0]
            self._active = slots[np.argsort(self.ids[slots], kind="stable")]
        return self._active
