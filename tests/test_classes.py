"""The class catalogue matches DESIGN.md §2."""

from __future__ import annotations

import numpy as np
import pytest

from coopmap.classes import (
    CLASS_NAMES,
    CLASSES,
    NUM_CLASSES,
    NUM_SEG_CLASSES,
    OBSTACLE,
    class_by_name,
    class_info,
    instance_palette,
    invalid_seg_values,
    seg_palette,
    yaw_symmetric_mask,
)

DESIGN_ORDER = [
    "person",
    "trash_bin",
    "chair",
    "pallet_box",
    "table",
    "trash_can",
    "cart",
    "pallet_jack",
    "youbot",
    "rbkairos",
    "p3dx",
    "robotino",
    "p3at",
    "lift",
]
DESIGN_HEIGHTS = {
    "trash_bin": 0.44, "chair": 1.27, "pallet_box": 1.1, "table": 0.8, "trash_can": 1.3, "cart": 1.16,
    "pallet_jack": 0.97, "youbot": 0.5, "rbkairos": 0.5, "p3dx": 0.41, "robotino": 0.28, "p3at": 0.44, "lift": 2.01,
}  # fmt: skip


def test_ids_names_and_seg_values() -> None:
    assert NUM_CLASSES == 14 and NUM_SEG_CLASSES == 15
    assert list(CLASS_NAMES) == DESIGN_ORDER
    for i, c in enumerate(CLASSES):
        assert (
            c.id == i and c.seg_value == i + 1 and class_info(i) is c and class_by_name(c.name) is c
        )


def test_dimensions_follow_the_authors_models() -> None:
    for name, h in DESIGN_HEIGHTS.items():
        assert class_by_name(name).dims[2] == pytest.approx(h)
    assert 1.6 <= class_by_name("person").dims[2] <= 1.9
    assert class_by_name("p3dx").dims[:2] == pytest.approx((0.381, 0.455))
    assert class_by_name("p3at").dims[:2] == pytest.approx((0.497, 0.508))
    assert class_by_name("youbot").dims[:2] == pytest.approx((0.38, 0.58))
    for c in CLASSES:
        lo, nominal, hi = np.array(c.dims_min), np.array(c.dims), np.array(c.dims_max)
        assert (lo <= nominal).all() and (nominal <= hi).all(), c.name
        assert c.group in {"person", "robot", "object"}


def test_yaw_symmetric_classes() -> None:
    mask = yaw_symmetric_mask()
    assert mask.shape == (14,) and mask.dtype == bool
    assert {CLASS_NAMES[i] for i in np.flatnonzero(mask)} == {
        "trash_bin",
        "pallet_box",  # ours, beside DESIGN.md's four: a pallet's load has no front
        "trash_can",
        "cart",
        "lift",
    }


def test_palettes() -> None:
    pal = seg_palette()
    assert pal.shape == (15, 3) and pal.dtype == np.uint8 and not pal[0].any()
    assert len({tuple(c) for c in pal}) == 15  # every class distinguishable
    inst = instance_palette(50)
    assert inst.shape == (50, 3) and not inst[0].any() and len({tuple(c) for c in inst[1:]}) == 49
    np.testing.assert_array_equal(inst, instance_palette(50))


def test_unknown_class_raises() -> None:
    with pytest.raises(ValueError, match=r"class id 14 is not in 0\.\.13"):
        class_info(14)
    with pytest.raises(
        ValueError, match=r"unknown class name 'forklift'; expected one of person, "
    ):
        class_by_name("forklift")


def test_detection_robot_identity_is_the_rbkairos_entry() -> None:
    from coopmap.classes import (
        CLASSES,
        DETECTION_ROBOT,
        DETECTION_ROBOT_DIMS,
        DETECTION_ROBOT_ID,
    )

    assert DETECTION_ROBOT.name == "rbkairos" and DETECTION_ROBOT_ID == 9
    assert CLASSES[DETECTION_ROBOT_ID] is DETECTION_ROBOT
    assert DETECTION_ROBOT_DIMS == (0.67, 0.76) == DETECTION_ROBOT.dims[:2]


def test_published_class_maps_hold_the_classes_background_and_obstacle_only() -> None:
    seg = np.array([[0, 14, OBSTACLE], [15, 254, -1]], np.int16)
    assert invalid_seg_values(seg).tolist() == [[False, False, False], [True, True, True]]
    assert not invalid_seg_values(np.arange(NUM_SEG_CLASSES, dtype=np.uint8)).any()
