"""Constant-velocity Kalman filters, vectorised over instances.

Each instance carries two filters of the same form, a position filter (state x, y, vx,
vy) and a heading filter (state yaw, yaw rate). Both are written as per-axis filters of
state ``(p, v)`` with the white-noise-acceleration model::

    F = [[1, dt], [0, 1]]      Q = q [[dt^3/3, dt^2/2], [dt^2/2, dt]]      H = [1, 0]

The x and y axes have the same model and the same (isotropic) measurement noise, so they
share one 2 x 2 covariance: ``state`` is (N, A, 2) for A axes and ``cov`` is (N, 2, 2).
The heading filter wraps its innovation and its state to [-pi, pi).

:func:`cv_step` is :func:`cv_predict` then :func:`cv_update` of one filter in Python
floats, for the few filters of a cycle's reporting robots (numpy's per-call cost exceeds
the arithmetic there): the same operations in the same order, so the same results.
"""

from __future__ import annotations

import math

import numpy as np

from coopmap.geometry import wrap_angles

__all__ = ["cv_init", "cv_predict", "cv_predicted_variance", "cv_step", "cv_update"]


def cv_init(n: int, pos_var: np.ndarray | float, vel_var: np.ndarray | float) -> np.ndarray:
    """(n, 2, 2) float64 diagonal covariances diag(pos_var, vel_var)."""
    cov = np.zeros((n, 2, 2))
    cov[:, 0, 0] = pos_var
    cov[:, 1, 1] = vel_var
    return cov


def cv_predict(
    state: np.ndarray, cov: np.ndarray, dt: np.ndarray, q: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Predict N filters ``dt`` seconds ahead.

    Args:
        state: (N, A, 2) float64 per-axis (position, velocity).
        cov: (N, 2, 2) float64 shared per-axis covariance.
        dt: (N,) float64 seconds (>= 0).
        q: (N,) float64 acceleration noise spectral density.

    Returns:
        The predicted (state, cov), new arrays.
    """
    dt = np.asarray(dt, dtype=np.float64)
    out = state.copy()
    out[..., 0] += dt[:, None] * state[..., 1]
    p00, p01, p11 = cov[:, 0, 0], cov[:, 0, 1], cov[:, 1, 1]
    dt2 = dt * dt
    dt3 = dt2 * dt
    new = np.empty_like(cov)
    new[:, 0, 0] = p00 + 2 * dt * p01 + dt2 * p11 + q * dt3 / 3
    new[:, 0, 1] = new[:, 1, 0] = p01 + dt * p11 + q * dt2 / 2
    new[:, 1, 1] = p11 + q * dt
    return out, new


def cv_predicted_variance(cov: np.ndarray, dt: np.ndarray, q: np.ndarray) -> np.ndarray:
    """(N,) the predicted position variance of N filters ``dt`` s ahead: the [0, 0]
    entry of :func:`cv_predict`'s covariance, bit for bit (the same operations), without
    the rest. ``cov`` (N, 2, 2), ``dt`` and ``q`` (N,) as there."""
    dt = np.asarray(dt, dtype=np.float64)
    dt2 = dt * dt
    dt3 = dt2 * dt
    var: np.ndarray = cov[:, 0, 0] + 2 * dt * cov[:, 0, 1] + dt2 * cov[:, 1, 1] + q * dt3 / 3
    return var


def cv_update(
    state: np.ndarray, cov: np.ndarray, z: np.ndarray, r: np.ndarray | float, wrap: bool = False
) -> tuple[np.ndarray, np.ndarray]:
    """Fuse a position measurement into N filters.

    Args:
        state: (N, A, 2) float64 per-axis (position, velocity).
        cov: (N, 2, 2) float64 shared per-axis covariance.
        z: (N, A) float64 measured positions (m, or rad for the heading).
        r: (N,) float64 (or one float) measurement variance.
        wrap: treat positions as angles (innovation and result wrapped to [-pi, pi)).

    Returns:
        The updated (state, cov), new arrays.
    """
    innov = z - state[..., 0]
    if wrap:
        innov = wrap_angles(innov)
    s = cov[:, 0, 0] + r  # (N,)
    k0, k1 = cov[:, 0, 0] / s, cov[:, 1, 0] / s
    out = state.copy()
    out[..., 0] += k0[:, None] * innov
    out[..., 1] += k1[:, None] * innov
    if wrap:
        out[..., 0] = wrap_angles(out[..., 0])
    p00, p01, p11 = cov[:, 0, 0], cov[:, 0, 1], cov[:, 1, 1]
    new = np.empty_like(cov)
    new[:, 0, 0] = (1 - k0) * p00
    new[:, 0, 1] = new[:, 1, 0] = (1 - k0) * p01
    new[:, 1, 1] = p11 - k1 * p01
    return out, new


def cv_step(
    state: list[list[float]],
    cov: list[list[float]],
    dt: float,
    q: float,
    z: list[float],
    r: float,
    wrap: bool = False,
) -> tuple[list[list[float]], list[list[float]]]:
    """Predict one filter ``dt`` s ahead and fuse a measurement, in Python floats:
    :func:`cv_predict` then :func:`cv_update` of one row, bit for bit.

    Args:
        state: (A, 2) per-axis (position, velocity) as nested lists.
        cov: (2, 2) symmetric covariance as nested lists.
        dt: seconds (>= 0). q: acceleration noise spectral density.
        z: (A,) measured positions (m, or rad for the heading). r: measurement variance.
        wrap: treat positions as angles (innovation and result wrapped to [-pi, pi)).

    Returns:
        The updated (state, cov), new nested lists.
    """
    (p00, p01), (_, p11) = cov
    dt2 = dt * dt
    dt3 = dt2 * dt
    c00 = p00 + 2 * dt * p01 + dt2 * p11 + q * dt3 / 3  # the prediction
    c01 = p01 + dt * p11 + q * dt2 / 2
    c11 = p11 + q * dt
    s = c00 + r
    k0, k1 = c00 / s, c01 / s
    out = []
    for (p, v), measured in zip(state, z, strict=True):
        p = p + dt * v
        innov = measured - p
        if wrap:
            innov = (innov + math.pi) % (2 * math.pi) - math.pi
        p, v = p + k0 * innov, v + k1 * innov
        if wrap:
            p = (p + math.pi) % (2 * math.pi) - math.pi
        out.append([p, v])
    g = 1 - k0
    return out, [[g * c00, g * c01], [g * c01, c11 - k1 * c01]]
