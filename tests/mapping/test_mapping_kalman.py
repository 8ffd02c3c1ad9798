"""The vectorised constant-velocity filters against the textbook matrix form."""

from __future__ import annotations

import numpy as np
import pytest

from coopmap.errors import ConfigError
from coopmap.mapping import MappingConfig, load_mapping_config
from coopmap.mapping.kalman import (
    cv_init,
    cv_predict,
    cv_predicted_variance,
    cv_step,
    cv_update,
)


def _reference(
    x: np.ndarray, p: np.ndarray, dt: float, q: float, z: float, r: float
) -> tuple[np.ndarray, np.ndarray]:
    f = np.array([[1.0, dt], [0.0, 1.0]])
    qm = q * np.array([[dt**3 / 3, dt**2 / 2], [dt**2 / 2, dt]])
    x, p = f @ x, f @ p @ f.T + qm
    h = np.array([[1.0, 0.0]])
    s = h @ p @ h.T + r
    k = p @ h.T / s
    return x + (k * (z - h @ x)).ravel(), (np.eye(2) - k @ h) @ p


def test_matches_reference_filter() -> None:
    rng = np.random.default_rng(0)
    n = 6
    state = rng.normal(size=(n, 2, 2))
    a = rng.normal(size=(n, 2, 2))
    cov = a @ a.transpose(0, 2, 1) + 0.1 * np.eye(2)
    dt, q, z, r = (
        rng.uniform(0, 0.2, n),
        rng.uniform(0.01, 2, n),
        rng.normal(size=(n, 2)),
        rng.uniform(0.001, 0.1, n),
    )
    s1, p1 = cv_predict(state, cov, dt, q)
    s2, p2 = cv_update(s1, p1, z, r)
    for i in range(n):
        for axis in range(2):
            xr, pr = _reference(state[i, axis], cov[i], dt[i], q[i], z[i, axis], r[i])
            np.testing.assert_allclose(s2[i, axis], xr, rtol=1e-10, atol=1e-12)
            np.testing.assert_allclose(p2[i], pr, rtol=1e-10, atol=1e-12)


def test_angle_update_wraps() -> None:
    state = np.array([[[3.1, 0.0]]])
    cov = cv_init(1, 0.01, 0.01)
    out, _ = cv_update(state, cov, np.array([[-3.1]]), np.array([0.01]), wrap=True)
    assert -np.pi <= out[0, 0, 0] < np.pi
    assert (
        abs(np.angle(np.exp(1j * (out[0, 0, 0] - np.pi)))) < 0.05
    )  # moved across pi, not through 0


@pytest.mark.parametrize("axes, wrap", [(2, False), (1, True)])
def test_scalar_step_is_the_vectorised_filter_bit_for_bit(axes: int, wrap: bool) -> None:
    """``cv_step`` (one filter in Python floats, the few reporting robots) gives exactly
    ``cv_predict`` then ``cv_update``, angles included."""
    rng = np.random.default_rng(7 + axes)
    n = 200
    state = rng.normal(0.0, 4.0, (n, axes, 2))
    a = rng.normal(size=(n, 2, 2))
    cov = a @ a.transpose(0, 2, 1) + 0.01 * np.eye(2)
    dt = np.where(rng.random(n) < 0.1, 0.0, rng.uniform(0.0, 0.3, n))
    q, r = rng.uniform(0.0, 4.0, n), float(rng.uniform(1e-4, 0.1))
    z = rng.uniform(-np.pi, np.pi, (n, axes)) if wrap else rng.normal(0.0, 4.0, (n, axes))
    s1, p1 = cv_predict(state, cov, dt, q)
    s2, p2 = cv_update(s1, p1, z, r, wrap=wrap)
    for i in range(n):
        x, p = cv_step(
            state[i].tolist(), cov[i].tolist(), float(dt[i]), float(q[i]), z[i].tolist(), r, wrap
        )
        assert np.array(x).tobytes() == s2[i].tobytes()
        assert np.array(p).tobytes() == p2[i].tobytes()


def test_predicted_variance_is_the_prediction_bit_for_bit() -> None:
    """``cv_predicted_variance`` (the position filter's NIS before its q is settled) is
    ``cv_predict``'s predicted position variance exactly."""
    rng = np.random.default_rng(3)
    n = 500
    a = rng.normal(size=(n, 2, 2))
    cov = a @ a.transpose(0, 2, 1) + 0.01 * np.eye(2)
    dt = np.where(rng.random(n) < 0.1, 0.0, rng.uniform(0.0, 0.3, n))
    q = rng.uniform(0.0, 4.0, n)
    _, p = cv_predict(rng.normal(size=(n, 2, 2)), cov, dt, q)
    assert cv_predicted_variance(cov, dt, q).tobytes() == p[:, 0, 0].copy().tobytes()


def test_default_preset_equals_model_defaults() -> None:
    assert load_mapping_config("default") == MappingConfig()


def test_unknown_key_is_rejected(tmp_path) -> None:  # type: ignore[no-untyped-def]
    p = tmp_path / "m.yaml"
    p.write_text("min_confidence: 0.3\nkalman:\n  pos_sigmaa: 0.1\n")
    with pytest.raises(ConfigError, match=r"kalman\.pos_sigmaa: unknown key"):
        load_mapping_config(p)
    with pytest.raises(ConfigError, match="no mapping preset named 'nope'"):
        load_mapping_config("nope")
