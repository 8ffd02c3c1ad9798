"""The class catalogue (DESIGN.md §2): defined once, read everywhere.

Class ids are 0..13; the segmentation value of a class is ``id + 1`` and 0 is
background. Dimensions are metres: ``w`` across the heading, ``l`` along it, ``h``
height above the floor. ``dims_min`` / ``dims_max`` bound the per-instance variation
of the simulator's assets and are what label checks compare against.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from coopmap.errors import ConfigError, InputError

__all__ = [
    "BACKGROUND_COLOR",
    "CLASSES",
    "CLASS_NAMES",
    "DETECTION_ROBOT",
    "DETECTION_ROBOT_DIMS",
    "DETECTION_ROBOT_ID",
    "DETECTION_ROBOT_SENSOR_OFFSET",
    "NUM_CLASSES",
    "NUM_SEG_CLASSES",
    "OBSTACLE",
    "ClassInfo",
    "class_by_name",
    "class_info",
    "instance_palette",
    "invalid_seg_values",
    "seg_palette",
    "yaw_symmetric_mask",
]


@dataclass(frozen=True, slots=True)
class ClassInfo:
    """One entry of the catalogue.

    Attributes:
        id: class id, 0..13.
        name: snake_case name used in files and reports.
        display: human-readable name (the paper's Table 1 spelling).
        dims: nominal (w, l, h) in metres.
        dims_min: smallest (w, l, h) an instance may have, metres.
        dims_max: largest (w, l, h) an instance may have, metres.
        yaw_symmetric: yaw is ambiguous by pi (scored modulo pi): trash bin, trash can,
            cart and lift (DESIGN.md), and the pallet box: a EUR pallet is symmetric
            under a half turn and its load sits anywhere on it, so nothing tells its
            front from its back (a forklift needs the axis, not a front).
        color: display colour, RGB uint8.
        group: "person", "robot" or "object" (the scene sampler's caps).
    """

    id: int
    name: str
    display: str
    dims: tuple[float, float, float]
    dims_min: tuple[float, float, float]
    dims_max: tuple[float, float, float]
    yaw_symmetric: bool
    color: tuple[int, int, int]
    group: str

    @property
    def seg_value(self) -> int:
        """Value of this class in a segmentation map (id + 1; 0 is background)."""
        return self.id + 1


CLASSES: tuple[ClassInfo, ...] = (
    ClassInfo(
        0,
        "person",
        "Person",
        (0.50, 0.35, 1.75),
        (0.36, 0.20, 1.50),
        (1.00, 1.00, 1.95),
        False,
        (220, 20, 60),
        "person",
    ),
    ClassInfo(
        1,
        "trash_bin",
        "Trash Bin",
        (0.40, 0.40, 0.44),
        (0.30, 0.30, 0.38),
        (0.52, 0.52, 0.52),
        True,
        (255, 140, 0),
        "object",
    ),
    ClassInfo(
        2,
        "chair",
        "Chair",
        (0.62, 0.62, 1.27),
        (0.52, 0.52, 0.95),
        (0.74, 0.74, 1.35),
        False,
        (65, 105, 225),
        "object",
    ),
    ClassInfo(
        3,
        "pallet_box",
        "Pallet Box",
        (0.80, 1.20, 1.10),
        (0.78, 1.18, 0.80),
        (1.02, 1.22, 1.40),
        True,  # a load on a EUR pallet has no front a LiDAR can see (see yaw_symmetric)
        (139, 69, 19),
        "object",
    ),
    ClassInfo(
        4,
        "table",
        "Table",
        (0.80, 1.40, 0.80),
        (0.60, 0.80, 0.70),
        (1.00, 2.00, 0.90),
        False,
        (46, 139, 87),
        "object",
    ),
    ClassInfo(
        5,
        "trash_can",
        "Trash Can",
        (0.60, 0.60, 1.30),
        (0.45, 0.45, 1.10),
        (0.75, 0.75, 1.40),
        True,
        (255, 215, 0),
        "object",
    ),
    ClassInfo(
        6,
        "cart",
        "Cart",
        (0.60, 1.00, 1.16),
        (0.50, 0.80, 0.95),
        (0.80, 1.30, 1.25),
        True,
        (0, 206, 209),
        "object",
    ),
    ClassInfo(
        7,
        "pallet_jack",
        "Pallet Jack",
        (0.56, 1.60, 0.97),
        (0.50, 1.45, 0.90),
        (0.72, 1.90, 1.30),
        False,
        (199, 21, 133),
        "object",
    ),
    ClassInfo(
        8,
        "youbot",
        "Youbot",
        (0.38, 0.58, 0.50),
        (0.36, 0.56, 0.40),
        (0.40, 0.60, 0.70),
        False,
        (255, 105, 180),
        "robot",
    ),
    ClassInfo(
        9,
        "rbkairos",
        "RB-Kairos",
        (0.67, 0.76, 0.50),
        (0.64, 0.72, 0.45),
        (0.70, 0.80, 1.30),
        False,
        (148, 0, 211),
        "robot",
    ),
    ClassInfo(
        10,
        "p3dx",
        "Pioneer 3-DX",
        (0.381, 0.455, 0.41),
        (0.37, 0.44, 0.24),
        (0.40, 0.47, 0.45),
        False,
        (50, 205, 50),
        "robot",
    ),
    ClassInfo(
        11,
        "robotino",
        "Robotino",
        (0.37, 0.37, 0.28),
        (0.36, 0.36, 0.20),
        (0.38, 0.38, 0.45),
        False,
        (30, 144, 255),
        "robot",
    ),
    ClassInfo(
        12,
        "p3at",
        "Pioneer 3-AT",
        (0.497, 0.508, 0.44),
        (0.48, 0.50, 0.27),
        (0.52, 0.52, 0.48),
        False,
        (255, 69, 0),
        "robot",
    ),
    ClassInfo(
        13,
        "lift",
        "Lift",
        (0.80, 1.20, 2.01),
        (0.70, 1.00, 1.80),
        (0.90, 1.40, 2.20),
        True,
        (112, 128, 144),
        "robot",
    ),
)

NUM_CLASSES: int = len(CLASSES)
"""Number of object classes (14)."""
NUM_SEG_CLASSES: int = NUM_CLASSES + 1
"""Number of segmentation values, background included (15)."""
OBSTACLE: int = 255
"""Segmentation value of the *published* class map (the detector's ``/segmentation``, a
:class:`~coopmap.mapping.instances.RobotFrame`'s ``class_map``) for a cell the network
calls background but where the LiDAR has returns above the floor (walls, racks, an object
the head missed): the map builder counts it as support against free-space evidence and
as a blocked line of sight, never as an object's footprint. Never a training label."""
CLASS_NAMES: tuple[str, ...] = tuple(c.name for c in CLASSES)
BACKGROUND_COLOR: tuple[int, int, int] = (0, 0, 0)

_BY_NAME = {c.name: c for c in CLASSES}

DETECTION_ROBOT: ClassInfo = _BY_NAME["rbkairos"]
"""The detection robots' own class (RB-Kairos): the robots that carry the LiDARs and send
their detections; the map builder adds them from their poses and the paper's Table 3
leaves them out."""
DETECTION_ROBOT_ID: int = DETECTION_ROBOT.id
"""Class id of the detection robots (9)."""
DETECTION_ROBOT_DIMS: tuple[float, float] = DETECTION_ROBOT.dims[:2]
"""Nominal footprint ``(w, l)`` of a detection robot, m (0.67 x 0.76)."""
DETECTION_ROBOT_SENSOR_OFFSET: float = 0.3
"""Nominal distance of a detection robot's LiDAR ahead of its base centre, m (the
simulator's mount, ``RobotSpec.sensor_offset``): the robots report their sensor frame's
pose, their footprint is centred on the base."""


def class_info(class_id: int) -> ClassInfo:
    """Return the catalogue entry of ``class_id`` (0..13).

    Raises:
        InputError: ``class_id`` is out of range (a ``ValueError``).
    """
    if not 0 <= int(class_id) < NUM_CLASSES:
        raise InputError(f"class id {class_id!r} is not in 0..{NUM_CLASSES - 1}")
    return CLASSES[int(class_id)]


def class_by_name(name: str) -> ClassInfo:
    """Return the catalogue entry called ``name``.

    Raises:
        ConfigError: no such class (names the choices; a ``ValueError``).
    """
    try:
        return _BY_NAME[name]
    except KeyError:
        raise ConfigError(
            f"unknown class name {name!r}; expected one of {', '.join(CLASS_NAMES)}"
        ) from None


def seg_palette() -> np.ndarray:
    """(15, 3) uint8 colours indexed by segmentation value (0 = background)."""
    return np.array([BACKGROUND_COLOR, *(c.color for c in CLASSES)], dtype=np.uint8)


def invalid_seg_values(seg: np.ndarray) -> np.ndarray:
    """(h, w) bool: the cells of a published class map that hold neither a segmentation
    value (0..14) nor :data:`OBSTACLE` (the readers' one check)."""
    seg = np.asarray(seg)
    bad: np.ndarray = ((seg < 0) | (seg >= NUM_SEG_CLASSES)) & (seg != OBSTACLE)
    return bad


def yaw_symmetric_mask() -> np.ndarray:
    """(14,) bool, True where the class's yaw is scored modulo pi."""
    return np.array([c.yaw_symmetric for c in CLASSES], dtype=bool)


def instance_palette(n: int, seed: int = 7) -> np.ndarray:
    """(n, 3) uint8 distinct-looking colours for instance ids; row 0 is black."""
    rng = np.random.default_rng(seed)
    hues = (np.arange(n) * 0.618033988749895 + rng.random()) % 1.0
    sat = 0.55 + 0.4 * rng.random(n)
    val = 0.75 + 0.25 * rng.random(n)
    i = np.floor(hues * 6).astype(int) % 6
    f = hues * 6 - np.floor(hues * 6)
    p, q, t = val * (1 - sat), val * (1 - f * sat), val * (1 - (1 - f) * sat)
    table = np.stack(
        [
            np.choose(i, [val, q, p, p, t, val]),
            np.choose(i, [t, val, val, q, p, p]),
            np.choose(i, [p, p, t, val, val, q]),
        ],
        axis=1,
    )
    out = (table * 255).astype(np.uint8)
    if n:
        out[0] = 0
    return out
