"""SE(2) poses and angles (geometry.py): wrapping, differences, compose / inverse / matrix."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from coopmap.errors import InputError
from coopmap.geometry import Pose2D, angle_diff, fold_angles, wrap_angle, wrap_angles

angles = st.floats(-20 * math.pi, 20 * math.pi, allow_nan=False)
coords = st.floats(-100, 100, allow_nan=False)


def test_wrap_angle_reference_values_and_range() -> None:
    assert wrap_angle(math.pi) == pytest.approx(-math.pi)  # [-pi, pi): pi maps to -pi
    assert wrap_angle(-math.pi) == pytest.approx(-math.pi)
    assert wrap_angle(3 * math.pi / 2) == pytest.approx(-math.pi / 2)
    assert wrap_angle(0.25) == 0.25
    a = np.linspace(-30, 30, 2001)
    w = wrap_angle(a)
    assert isinstance(w, np.ndarray) and w.dtype == np.float64
    assert np.all((w >= -math.pi) & (w < math.pi))
    np.testing.assert_allclose(np.cos(w), np.cos(a), atol=1e-12)
    np.testing.assert_allclose(np.sin(w), np.sin(a), atol=1e-12)


def test_angle_diff_is_the_short_way_round_and_honours_the_period() -> None:
    assert angle_diff(math.pi - 0.1, -math.pi + 0.1) == pytest.approx(0.2)
    assert angle_diff(0.0, math.pi) == pytest.approx(math.pi)
    assert angle_diff(0.0, math.pi, period=math.pi) == pytest.approx(0.0)  # symmetric classes
    assert angle_diff(0.3, 0.3 + math.pi + 0.05, period=math.pi) == pytest.approx(0.05)


@settings(max_examples=100, deadline=None)
@given(coords, coords, angles, coords, coords, angles)
def test_compose_inverse_and_matrix_agree(
    x: float, y: float, yaw: float, x2: float, y2: float, yaw2: float
) -> None:
    a, b = Pose2D(x, y, yaw), Pose2D(x2, y2, yaw2)
    ab = a @ b
    np.testing.assert_allclose(ab.matrix(), a.matrix() @ b.matrix(), atol=1e-9)
    ident = a @ a.inverse()
    assert ident.x == pytest.approx(0, abs=1e-9) and ident.y == pytest.approx(0, abs=1e-9)
    assert angle_diff(ident.yaw, 0.0) == pytest.approx(0, abs=1e-12)
    back = Pose2D.from_matrix(a.matrix())
    assert (back.x, back.y) == pytest.approx((x, y)) and angle_diff(back.yaw, yaw) < 1e-9
    pts = np.array([[1.0, 2.0], [-3.0, 0.5]])
    np.testing.assert_allclose(
        a.inverse().apply(a.apply(pts)), pts, atol=1e-9 * max(1.0, abs(x), abs(y))
    )


def test_apply_keeps_dtype_and_from_matrix_checks_shape() -> None:
    out = Pose2D(1.0, 0.0, math.pi / 2).apply(np.array([[1.0, 0.0]], np.float32))
    assert out.dtype == np.float32
    np.testing.assert_allclose(out, [[1.0, 1.0]], atol=1e-6)
    with pytest.raises(InputError, match=r"shape \(3, 3\), got \(2, 2\)"):
        Pose2D.from_matrix(np.eye(2))


def test_wrap_and_fold_angles_reference_values() -> None:
    a = np.array([-math.pi, -0.5, 0.0, math.pi / 2, math.pi, 3 * math.pi / 2, 7.0])
    np.testing.assert_allclose(
        wrap_angles(a), [-math.pi, -0.5, 0, math.pi / 2, -math.pi, -math.pi / 2, 7 - 2 * math.pi]
    )
    np.testing.assert_allclose(
        fold_angles(a), [0, -0.5, 0, -math.pi / 2, 0, -math.pi / 2, 7 - 2 * math.pi]
    )
    np.testing.assert_array_equal(wrap_angles(a), wrap_angle(a))
