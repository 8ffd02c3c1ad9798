"""Procedural mobile robots with their real silhouettes.

KUKA youBot (mecanum base and 5-dof arm), Robotnik RB-Kairos (mecanum base and a UR
arm), Pioneer 3-DX (two drive wheels and a rear caster), Pioneer 3-AT (four wheels),
Festo Robotino (round, three omni wheels) and a mecanum lift robot with its mast. Every
function returns an Asset in the object frame (+x = forward, z up, on z = 0).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import cache

import numpy as np

from coopmap.classes import CLASSES
from coopmap.sim.assets.base import Asset, MeshBuilder, rot_x, sample_dims

__all__ = [
    "ROBOT_VARIANTS",
    "make_lift",
    "make_p3at",
    "make_p3dx",
    "make_rbkairos",
    "make_robotino",
    "make_youbot",
]


@cache
def _unit_mecanum_rollers(hand: int) -> tuple[np.ndarray, np.ndarray]:
    """(V, 3) vertices, (F, 3) faces of 8 slanted rollers of a radius-1, width-1 wheel."""
    b = MeshBuilder(np.random.default_rng(0))
    for k in range(8):
        a = 2 * np.pi * k / 8
        p = np.array([0.82 * np.cos(a), 0.0, 0.82 * np.sin(a)])
        d = np.array([-np.sin(a), 0.0, np.cos(a)]) * 0.35 + np.array([0.0, hand * 1.0, 0.0])
        d = d / np.linalg.norm(d) / 2
        b.rod(p - d, p + d, 0.18, "rubber", sections=6)
    m = b.build(-1, "mecanum", clamp=False, normalise=False).mesh
    return np.asarray(m.vertices), np.asarray(m.faces)


def _mecanum(b: MeshBuilder, center: Sequence[float], r: float, width: float, hand: int) -> None:
    """Mecanum wheel (axle along y): a hub and 8 rollers slanted 45 deg, ``hand`` +-1."""
    b.cylinder(center, r * 0.7, width * 1.02, "dark_metal", sections=12, rotation=rot_x(np.pi / 2))
    v, f = _unit_mecanum_rollers(hand)
    b.add_raw(v * np.array([r, width, r]) + np.asarray(center), f, "rubber")


def _chain(
    start: np.ndarray,
    yaw: float,
    pitches: Sequence[float] | np.ndarray,
    lengths: Sequence[float],
) -> np.ndarray:
    """(K+1, 3) joint points of a planar arm; pitch 0 = straight up, + tips towards ``yaw``."""
    pts = [np.asarray(start, dtype=np.float64)]
    u = np.array([np.cos(yaw), np.sin(yaw)])
    for th, ln in zip(pitches, lengths, strict=True):
        step = ln * np.array([u[0] * np.sin(th), u[1] * np.sin(th), np.cos(th)])
        pts.append(pts[-1] + step)
    return np.stack(pts)


def _fits(
    pts: np.ndarray, half_l: float, half_w: float, z_lo: float, z_hi: float, pad: float
) -> bool:
    """All arm points (with a radius ``pad``) inside the footprint and height bounds."""
    return bool(
        np.all(np.abs(pts[:, 0]) <= half_l - pad)
        and np.all(np.abs(pts[:, 1]) <= half_w - pad)
        and np.all(pts[:, 2] >= z_lo)
        and np.all(pts[:, 2] + pad <= z_hi)
    )


@dataclass(frozen=True, slots=True)
class _ArmPose:
    """The joint-pitch ranges of one arm pose (rad, one per link from the base).

    Attributes:
        pitch_lo, pitch_hi: each link's pitch from vertical is drawn uniformly between them.
        fallback: the pitches used (at yaw pi) when 40 draws do not fit the base.
        yaw_range: the arm's yaw about the base joint is drawn uniformly in it.
    """

    pitch_lo: tuple[float, ...]
    pitch_hi: tuple[float, ...]
    fallback: tuple[float, ...]
    yaw_range: tuple[float, float] = (np.pi / 2, 3 * np.pi / 2)


_YOUBOT_FOLDED = _ArmPose((-0.6, 1.6, 2.2, 2.0), (0.3, 2.4, 3.0, 3.1), (0.0, 2.0, 2.8, 3.0))
_YOUBOT_UP = _ArmPose(
    (-0.5, -0.9, -1.5, -2.0), (0.5, 0.9, 1.5, 2.0), (0.0, 0.6, 1.6, 2.4), (0.0, 2 * np.pi)
)
_UR_FOLDED = _ArmPose(
    (-0.1, 1.4, -1.75, -3.1),
    (0.1, 1.75, -1.35, -2.0),
    (0.0, 1.57, -1.57, -2.8),
    (np.pi - 0.35, np.pi + 0.35),
)
_UR_RAISED = _ArmPose(
    (-0.1, -0.5, -0.2, -2.5), (0.1, 0.5, 2.6, 2.5), (0.0, 0.0, 2.6, 2.0), (0.0, 2 * np.pi)
)


def _sample_arm(
    rng: np.random.Generator,
    start: np.ndarray,
    lengths: Sequence[float],
    pose: _ArmPose,
    bounds: tuple[float, float, float, float, float],
) -> np.ndarray:
    """(K + 1, 3) joint points of an arm from ``start`` (m): joint pitches drawn from
    ``pose`` until the arm fits ``bounds`` (half_l, half_w, z_lo, z_hi, pad)."""
    for _ in range(40):
        yaw = rng.uniform(*pose.yaw_range)
        p = rng.uniform(pose.pitch_lo, pose.pitch_hi)
        pts = _chain(start, yaw, p, lengths)
        if _fits(pts, *bounds):
            return pts
    return _chain(start, np.pi, pose.fallback, lengths)


def _draw_arm(b: MeshBuilder, pts: np.ndarray, radii: Sequence[float], material: str) -> None:
    for k in range(len(pts) - 1):
        b.rod(pts[k], pts[k + 1], radii[k], material, sections=10)
        b.sphere(pts[k + 1], radii[k] * 1.1, material)


# --- 8 youbot -------------------------------------------------------------------------------


def make_youbot(rng: np.random.Generator, variant: str) -> Asset:
    """KUKA youBot: 0.58 x 0.38 m mecanum base, 5-dof arm near the front.

    Variants: ``arm_folded`` (the arm folded back over the base, about 0.5 m high) and
    ``arm_up`` (the arm raised and bent, up to 0.7 m).
    """
    b = MeshBuilder(rng)
    l_ = rng.uniform(0.565, 0.595)
    w = rng.uniform(0.365, 0.395)
    wr = 0.05
    wheel_w = 0.05
    body_w = w - 2 * wheel_w - 0.01
    orange = "painted_metal"
    b.box((0, 0, 0.085), (l_, body_w, 0.1), orange)
    b.box((0, 0, 0.14), (l_ - 0.06, body_w + 0.02, 0.012), "dark_plastic")
    for sx in (-1, 1):
        for sy in (-1, 1):
            _mecanum(b, (sx * (l_ / 2 - 0.1), sy * (w / 2 - wheel_w / 2), wr), wr, wheel_w, sx * sy)
    # arm: base joint on a turret at x = +0.14
    mount = np.array([0.14, 0.0, 0.146])
    b.cylinder(mount + np.array([0, 0, 0.036]), 0.075, 0.072, orange, sections=16)
    b.cylinder(mount + np.array([0, 0, 0.09]), 0.06, 0.04, "dark_metal", sections=16)
    start = mount + np.array([0, 0, 0.11])
    lengths = (0.155, 0.135, 0.11, 0.10)
    folded = variant == "arm_folded"
    bounds = (l_ / 2, w / 2, 0.15, 0.56 if folded else 0.69, 0.04)
    pts = _sample_arm(rng, start, lengths, _YOUBOT_FOLDED if folded else _YOUBOT_UP, bounds)
    _draw_arm(b, pts, (0.045, 0.04, 0.035, 0.03), orange)
    tip = pts[-1]
    b.box(tip, (0.04, 0.07, 0.03), "dark_metal")  # gripper
    return b.build(8, f"youbot/{variant}")


# --- 9 rbkairos -----------------------------------------------------------------------------


def make_rbkairos(rng: np.random.Generator, variant: str) -> Asset:
    """Robotnik RB-Kairos: 0.76 x 0.67 m mecanum base with a UR5/UR10 arm.

    Variants: ``arm_folded`` (the arm folded over the base, about 0.5 m) and
    ``arm_raised`` (the arm up, up to 1.3 m).
    """
    b = MeshBuilder(rng)
    l_ = rng.uniform(0.73, 0.79)
    w = rng.uniform(0.65, 0.69)
    wr = 0.0762  # 6-inch mecanum wheels
    ww = 0.08
    body_h = rng.uniform(0.26, 0.30)
    body = "painted_metal"
    b.box((0, 0, (0.04 + body_h) / 2), (l_ - 0.01, w - 2 * ww - 0.02, body_h - 0.04), body)
    b.box((0, 0, body_h - 0.01), (l_, w, 0.02), "dark_plastic")  # top cover
    for sx in (-1, 1):  # bumpers
        b.box((sx * (l_ / 2 - 0.02), 0, 0.1), (0.04, w - 0.02, 0.08), "rubber")
    for sx in (-1, 1):
        for sy in (-1, 1):
            _mecanum(b, (sx * (l_ / 2 - 0.16), sy * (w / 2 - ww / 2), wr), wr, ww, sx * sy)
    # safety laser scanners at two corners
    for s in (-1, 1):
        b.cylinder(
            (s * (l_ / 2 - 0.07), s * (w / 2 - 0.07), body_h + 0.04), 0.05, 0.08, "dark_plastic", 12
        )
    # UR arm base at the front-centre
    mount = np.array([rng.uniform(0.12, 0.18), 0.0, body_h])
    b.cylinder(mount + np.array([0, 0, 0.045]), 0.075, 0.09, "metal", sections=16)
    start = mount + np.array([0, 0, 0.09])
    # a UR10 (longer links) only stands upright; folded, the arm is a UR5
    ur10 = variant == "arm_raised" and rng.random() < 0.3
    lengths = (0.09, 0.61, 0.57, 0.12) if ur10 else (0.09, 0.425, 0.39, 0.11)
    radii = (0.06, 0.055, 0.045, 0.04)
    folded = variant == "arm_folded"
    z_hi = rng.uniform(0.53, 0.62) if folded else 1.29
    bounds = (l_ / 2, w / 2, body_h + 0.02, z_hi, 0.06)
    pts = _sample_arm(rng, start, lengths, _UR_FOLDED if folded else _UR_RAISED, bounds)
    _draw_arm(b, pts, radii, "metal")
    b.cylinder(pts[-1], 0.045, 0.06, "dark_metal", sections=12)  # tool flange
    return b.build(9, f"rbkairos/{variant}")


# --- 10 p3dx --------------------------------------------------------------------------------


def _pioneer_deck(b: MeshBuilder, l_: float, w_body: float, z0: float, z1: float, mat: str) -> None:
    """Pioneer chassis: a box with the front sonar array's bevelled nose and a top plate."""
    b.box((-0.03, 0, (z0 + z1) / 2), (l_ - 0.08, w_body, z1 - z0), mat)
    b.cylinder(
        (l_ / 2 - 0.12, 0, (z0 + z1) / 2), 0.12, z1 - z0, mat, sections=8, radius_y=w_body / 2
    )
    b.cylinder(
        (-(l_ / 2 - 0.12), 0, (z0 + z1) / 2), 0.12, z1 - z0, mat, sections=8, radius_y=w_body / 2
    )


def make_p3dx(rng: np.random.Generator, variant: str) -> Asset:
    """Pioneer 3-DX: 0.455 x 0.381 m, two 0.195 m drive wheels, a rear caster.

    Variants: ``bare`` (0.24-0.3 m), ``laser`` (a SICK LMS on the deck, about 0.41 m),
    ``camera`` (a pan-tilt camera on a short mast).
    """
    b = MeshBuilder(rng)
    l_ = rng.uniform(0.445, 0.465)
    w = rng.uniform(0.375, 0.395)
    wr = 0.0975
    ww = 0.047
    red = "painted_metal"
    top = rng.uniform(0.242, 0.26)
    _pioneer_deck(b, l_, w - 2 * ww - 0.02, 0.06, top - 0.01, red)
    b.box((-0.01, 0, top - 0.005), (l_ - 0.05, w - 2 * ww - 0.03, 0.01), "dark_plastic")  # deck
    for s in (-1, 1):
        b.wheel((0.0, s * (w / 2 - ww / 2), wr), wr, ww)
    b.wheel((-(l_ / 2 - 0.06), 0.0, 0.0375), 0.0375, 0.03)  # caster
    b.box((-(l_ / 2 - 0.06), 0.0, 0.075), (0.05, 0.04, 0.04), "metal")
    h = float(CLASSES[10].dims_max[2]) - 0.01
    if variant == "laser":
        lh = rng.uniform(0.14, min(0.19, h - top))
        b.box((0.09, 0, top + lh / 2), (0.155, 0.156, lh), "painted_metal")
        b.box((0.17, 0, top + lh * 0.6), (0.01, 0.12, lh * 0.3), "glass")
    elif variant == "camera":
        mh = rng.uniform(0.08, min(0.14, h - top - 0.07))
        b.rod((0.12, 0, top), (0.12, 0, top + mh), 0.012, "metal")
        b.box((0.12, 0, top + mh + 0.035), (0.1, 0.13, 0.07), "dark_plastic")
    return b.build(10, f"p3dx/{variant}")


# --- 11 robotino ----------------------------------------------------------------------------


def make_robotino(rng: np.random.Generator, variant: str) -> Asset:
    """Festo Robotino: round 0.37 m chassis with bumper ring and three omni wheels.

    Variants: ``base`` (0.21-0.3 m) and ``tower`` (a sensor / camera column, up to 0.45 m).
    """
    b = MeshBuilder(rng)
    r = rng.uniform(0.182, 0.188)
    h0 = rng.uniform(0.2, 0.26)
    b.cylinder((0, 0, 0.045), r, 0.05, "rubber", sections=24)  # bumper ring
    b.cylinder((0, 0, (0.02 + h0) / 2), r - 0.012, h0 - 0.02, "metal", sections=24)
    b.cylinder((0, 0, h0 - 0.006), r - 0.02, 0.012, "dark_plastic", sections=24)  # top plate
    for k in range(3):  # omni wheels in their recesses, 120 deg apart
        a = np.pi / 3 + 2 * np.pi * k / 3
        c = np.array([(r - 0.05) * np.cos(a), (r - 0.05) * np.sin(a), 0.04])
        b.cylinder(
            c,
            0.04,
            0.035,
            "rubber",
            sections=12,
            rotation=np.array([[np.cos(a), 0, -np.sin(a)], [np.sin(a), 0, np.cos(a)], [0, -1, 0]])
            @ rot_x(0),
        )
    if variant == "tower":
        th = rng.uniform(0.1, 0.43 - h0)
        b.cylinder((0.0, 0, h0 + th / 2), 0.03, th, "metal", sections=12)
        b.box((0.04, 0, h0 + th - 0.025), (0.06, 0.1, 0.05), "dark_plastic")
    else:
        b.box((r - 0.06, 0, h0 + 0.02), (0.05, 0.08, 0.04), "dark_plastic")  # camera head
    return b.build(11, f"robotino/{variant}")


# --- 12 p3at --------------------------------------------------------------------------------


def make_p3at(rng: np.random.Generator, variant: str) -> Asset:
    """Pioneer 3-AT: 0.508 x 0.497 m, four 0.215 m wheels outside the body.

    Variants: ``bare`` (0.27-0.3 m) and ``laser`` (a SICK LMS on the deck, about 0.44 m).
    """
    b = MeshBuilder(rng)
    l_ = rng.uniform(0.502, 0.518)
    w = rng.uniform(0.485, 0.515)
    wr = 0.1075
    ww = 0.095
    top = rng.uniform(0.27, 0.29)
    _pioneer_deck(b, l_ - 0.01, w - 2 * ww - 0.02, 0.1, top - 0.01, "painted_metal")
    b.box((0, 0, top - 0.005), (l_ - 0.07, w - 2 * ww - 0.03, 0.01), "dark_plastic")
    for sx in (-1, 1):
        for sy in (-1, 1):
            b.wheel((sx * (l_ / 2 - wr), sy * (w / 2 - ww / 2), wr), wr, ww)
    if variant == "laser":
        lh = rng.uniform(0.14, 0.19)
        b.box((0.1, 0, top + lh / 2), (0.155, 0.156, lh), "painted_metal")
        b.box((0.18, 0, top + lh * 0.6), (0.01, 0.12, lh * 0.3), "glass")
    return b.build(12, f"p3at/{variant}")


# --- 13 lift --------------------------------------------------------------------------------


def make_lift(rng: np.random.Generator, variant: str) -> Asset:
    """Mecanum lift robot: a low base on mecanum wheels with a lifting mast at the back.

    Variants: ``forks`` (a fork carriage on the mast, at a random height) and
    ``platform`` (a lifting table carried by the mast, at a random height).
    """
    w, l_, h = sample_dims(13, rng)
    b = MeshBuilder(rng)
    wr = rng.uniform(0.1, 0.13)
    ww = 0.09
    base_h = rng.uniform(0.28, 0.38)
    paint = "painted_metal"
    b.box((0, 0, (0.05 + base_h) / 2), (l_, w - 2 * ww - 0.02, base_h - 0.05), paint)
    b.box((0, 0, base_h - 0.01), (l_, w, 0.02), "dark_metal")
    for sx in (-1, 1):
        for sy in (-1, 1):
            _mecanum(b, (sx * (l_ / 2 - wr - 0.04), sy * (w / 2 - ww / 2), wr), wr, ww, sx * sy)
    # mast: two columns and a top beam at the back
    mx = -l_ / 2 + 0.08
    for s in (-1, 1):
        b.box((mx, s * (w / 2 - 0.1), (base_h + h) / 2), (0.1, 0.08, h - base_h), "metal")
    b.box((mx, 0, h - 0.04), (0.1, w - 0.12, 0.08), "metal")
    b.box((mx, 0, base_h + 0.2), (0.08, w - 0.2, 0.3), "dark_plastic")  # hydraulics
    lift_z = rng.uniform(base_h + 0.1, h - 0.4)
    b.box((mx + 0.07, 0, lift_z + 0.15), (0.05, w - 0.2, 0.3), paint)  # carriage
    if variant == "forks":
        for s in (-1, 1):
            b.box(
                (mx + 0.09 + (l_ - 0.25) / 2, s * 0.2, lift_z + 0.025),
                (l_ - 0.25, 0.12, 0.05),
                "metal",
            )
        if rng.random() < 0.4:  # a small load on the forks
            bh = min(rng.uniform(0.2, 0.4), h - lift_z - 0.1)
            b.box((0.1, 0, lift_z + 0.05 + bh / 2), (l_ * 0.6, w * 0.7, bh), "cardboard")
    else:
        b.box((mx + 0.09 + (l_ - 0.2) / 2, 0, lift_z + 0.03), (l_ - 0.2, w - 0.1, 0.06), paint)
    b.cylinder((mx, w / 2 - 0.1, h - 0.11), 0.03, 0.06, "plastic", sections=8)  # beacon
    return b.build(13, f"lift/{variant}")


ROBOT_VARIANTS: dict[int, tuple[tuple[str, ...], Callable[[np.random.Generator, str], Asset]]] = {
    8: (("arm_folded", "arm_up"), make_youbot),
    9: (("arm_folded", "arm_raised"), make_rbkairos),
    10: (("bare", "laser", "camera"), make_p3dx),
    11: (("base", "tower"), make_robotino),
    12: (("bare", "laser"), make_p3at),
    13: (("forks", "platform"), make_lift),
}
"""Class id -> (variant names, builder(rng, variant))."""
