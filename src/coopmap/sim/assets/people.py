"""Procedural people: eight body shapes, an articulated walking cycle, standing poses and
a variant carrying a box.

The body is a kinematic skeleton (pelvis, chest, neck, head, two 2-link arms and two
2-link legs with feet) with segment lengths from standard anthropometric proportions of
the stature H (hip joint 0.52 H, thigh 0.245 H, shank 0.246 H, shoulder 0.818 H, upper arm
0.186 H, forearm 0.146 H). The person faces +x. Limbs swing in the sagittal (x-z) plane:

- walking, phase p in [0, 1): hip pitch = A_hip sin(2 pi p) (the other leg half a cycle
  later), knee flexion peaking in the swing phase, arms swinging opposite to the legs;
- standing: straight legs, small random stance and arm gestures;
- carrying: walking legs, both forearms forward under a carton held at the chest.

All random choices are drawn from ``rng`` before the phase is used, so the same seed and
shape with a different phase gives the same person at another instant of the cycle.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from coopmap.errors import SimulationError
from coopmap.sim.assets.base import Asset, MeshBuilder, rot_y

__all__ = ["BODY_SHAPES", "POSES", "BodyShape", "make_person"]

POSES: tuple[str, ...] = ("walk", "stand", "carry")


@dataclass(frozen=True, slots=True)
class BodyShape:
    """Body proportions of one person type; lengths in metres, ``girth`` a limb scale."""

    name: str
    height: float
    shoulder_w: float  # across the deltoids
    hip_w: float
    depth: float  # chest front-back
    girth: float


BODY_SHAPES: tuple[BodyShape, ...] = (
    BodyShape("average_male", 1.78, 0.46, 0.36, 0.25, 1.00),
    BodyShape("tall_slim", 1.90, 0.45, 0.34, 0.22, 0.90),
    BodyShape("short_female", 1.60, 0.39, 0.37, 0.22, 0.90),
    BodyShape("average_female", 1.68, 0.40, 0.38, 0.23, 0.95),
    BodyShape("heavy", 1.75, 0.50, 0.42, 0.34, 1.25),
    BodyShape("athletic", 1.84, 0.50, 0.36, 0.26, 1.10),
    BodyShape("short_stocky", 1.65, 0.46, 0.40, 0.30, 1.15),
    BodyShape("slim_young", 1.70, 0.40, 0.33, 0.20, 0.85),
)
"""The eight body shapes (statures 1.60-1.90 m before per-instance variation)."""


def _limb_dir(pitch: float, abduct: float, side: int) -> np.ndarray:
    """Unit vector of a limb hanging down, pitched forward by ``pitch`` and out by ``abduct``."""
    d = np.array(
        [np.sin(pitch) * np.cos(abduct), side * np.sin(abduct), -np.cos(pitch) * np.cos(abduct)]
    )
    return d / np.linalg.norm(d)


def _walk_angles(
    phase: float, stride: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(2,) hip pitch, knee flexion, shoulder pitch, elbow flexion (rad) for legs/arms L, R."""
    t = 2 * np.pi * (np.array([phase, phase + 0.5]) % 1.0)
    hip = stride * np.sin(t)
    # the knee bends most in mid-swing, while the hip swings forward (cos t > 0)
    knee = 0.08 + 1.6 * stride * np.clip(np.sin(t + 1.1), 0.0, None) ** 2
    shoulder = -0.75 * stride * np.sin(t)
    elbow = 0.25 + 0.35 * stride * np.clip(-np.sin(t), 0.0, None)
    return hip, knee, shoulder, elbow


def make_person(
    rng: np.random.Generator,
    shape: int | None = None,
    phase: float | None = None,
    pose: str = "walk",
) -> Asset:
    """A person of body shape ``shape`` (0..7, None = random) in ``pose``.

    Args:
        rng: source of every random choice (size jitter, clothes, gestures).
        shape: index into :data:`BODY_SHAPES`.
        phase: walking-cycle phase in [0, 1) (wrapped; None = random); used by the
            ``walk`` and ``carry`` poses.
        pose: ``"walk"``, ``"stand"`` or ``"carry"``.

    Returns:
        Asset of class 0 named ``person/<pose>/<shape name>``; dims (w, l, h) with l the
        front-back extent (larger with a long stride) and w across the shoulders / arms.
    """
    if pose not in POSES:
        raise SimulationError(f"unknown person pose {pose!r}; expected one of {', '.join(POSES)}")
    if shape is None:
        shape = int(rng.integers(len(BODY_SHAPES)))
    if not 0 <= shape < len(BODY_SHAPES):
        raise SimulationError(f"person shape {shape!r} is not in 0..{len(BODY_SHAPES) - 1}")
    bs = BODY_SHAPES[shape]
    # --- every random draw happens here, before the phase is used
    jitter = rng.uniform(0.97, 1.03)
    H = float(np.clip(bs.height * jitter, 1.52, 1.93))
    s = H / bs.height
    sw, hw, dp, g = bs.shoulder_w * s, bs.hip_w * s, bs.depth * s, bs.girth
    stride = rng.uniform(0.26, 0.40)  # hip swing amplitude, rad (step length 0.5-0.75 m)
    rand_phase = rng.random()
    stance = rng.uniform(-0.12, 0.12, 2)  # standing: leg pitch
    spread = rng.uniform(0.0, 0.12, 2)  # standing: leg abduction
    gesture = int(rng.integers(4))
    arm_jit = rng.uniform(-0.1, 0.1, 4)
    box = rng.uniform([0.28, 0.30, 0.18], [0.48, 0.45, 0.38])  # carried carton (x, y, z)
    top = str(rng.choice(["cloth", "cloth_dark", "hi_vis", "cloth"]))
    legs = str(rng.choice(["cloth_dark", "cloth"]))
    headgear = int(rng.integers(3))  # 0 hair, 1 cap / helmet, 2 short hair
    lean = rng.uniform(0.0, 0.06)
    short_sleeves = bool(rng.random() < 0.3)
    b = MeshBuilder(rng)

    # --- joint angles
    if pose == "stand":
        hip = stance
        knee = np.abs(stance) * 0.3 + 0.02
        abduct_leg = spread
        if gesture == 0:  # arms hanging
            shoulder, elbow = (
                np.array([0.05, -0.05]) + arm_jit[:2],
                np.array([0.15, 0.2]) + arm_jit[2:],
            )
        elif gesture == 1:  # hands in front (tablet / phone)
            shoulder, elbow = (
                np.array([0.25, 0.3]) + arm_jit[:2],
                np.array([1.3, 1.4]) + arm_jit[2:],
            )
        elif gesture == 2:  # one hand up to the face
            shoulder, elbow = np.array([0.4, 0.0]) + arm_jit[:2], np.array([2.3, 0.2]) + arm_jit[2:]
        else:  # hands behind the back
            shoulder, elbow = (
                np.array([-0.3, -0.3]) + arm_jit[:2],
                np.array([0.9, 0.9]) + arm_jit[2:],
            )
        lean = lean * 0.3
    else:
        p = rand_phase if phase is None else float(phase)
        # carrying a load shortens the step
        hip, knee, shoulder, elbow = _walk_angles(p, stride * (0.8 if pose == "carry" else 1.0))
        abduct_leg = np.array([0.02, 0.02])
        if pose == "carry":
            shoulder = np.array([0.35, 0.35]) + arm_jit[:2] * 0.3
            elbow = np.array([1.25, 1.25]) + arm_jit[2:] * 0.3

    # --- skeleton (pelvis centre at the origin of x, y)
    hip_z = 0.52 * H
    thigh, shank = 0.245 * H, 0.246 * H
    upper, fore = 0.186 * H, 0.146 * H
    sh_z = 0.818 * H
    lean_rot = rot_y(lean)
    r_thigh, r_shank = 0.075 * g * s, 0.052 * g * s
    r_upper, r_fore = 0.045 * g * s, 0.036 * g * s

    def lean_pt(p: np.ndarray) -> np.ndarray:
        return lean_rot @ (p - np.array([0.0, 0.0, hip_z])) + np.array([0.0, 0.0, hip_z])

    # legs
    for i, side in enumerate((1, -1)):  # left (+y), right
        hj = np.array([0.0, side * (hw / 2 - r_thigh), hip_z])
        knee_p = hj + thigh * _limb_dir(hip[i], abduct_leg[i], side)
        ankle = knee_p + shank * _limb_dir(hip[i] - knee[i], abduct_leg[i], side)
        b.rod(hj, knee_p, r_thigh, legs, sections=10)
        b.sphere(knee_p, r_thigh * 0.85, legs)
        b.rod(knee_p, ankle, r_shank, legs, sections=10)
        foot_pitch = -0.6 * (hip[i] - knee[i])  # toes down at toe-off, up at heel strike
        foot_c = ankle + rot_y(foot_pitch) @ np.array([0.03 * H, 0.0, -0.03])
        b.box(foot_c, (0.15 * H, 0.095 * g, 0.07), "dark_plastic", rotation=rot_y(foot_pitch))
    # pelvis and torso
    b.cylinder(
        lean_pt(np.array([0.0, 0.0, hip_z + 0.03])),
        dp / 2 * 0.95,
        0.16 * H * 0.6,
        legs,
        sections=16,
        radius_y=hw / 2,
    )
    chest_lo, chest_hi = hip_z + 0.06 * H, sh_z + 0.01 * H
    b.cylinder(
        lean_rot @ np.array([0.0, 0.0, (chest_lo + chest_hi) / 2 - hip_z]) + (0, 0, hip_z),
        dp / 2,
        chest_hi - chest_lo,
        top,
        sections=16,
        rotation=lean_rot,
        radius_y=sw / 2 - r_upper * 1.6,
        taper=1.12,
    )
    neck = lean_pt(np.array([0.0, 0.0, sh_z + 0.035 * H]))
    b.rod(lean_pt(np.array([0.0, 0.0, sh_z])), neck, 0.055 * s, "skin")
    head_c = lean_pt(np.array([0.01, 0.0, H - 0.065 * H]))
    b.sphere(head_c, (0.1 * s, 0.078 * s, 0.115 * s), "skin", fine=True)
    if headgear == 0:
        b.sphere(head_c + np.array([-0.015, 0, 0.03]), (0.095 * s, 0.08 * s, 0.09 * s), "hair")
    elif headgear == 1:
        b.sphere(head_c + np.array([-0.005, 0, 0.045]), (0.105 * s, 0.088 * s, 0.075 * s), "hi_vis")
    # arms
    for i, side in enumerate((1, -1)):
        sj = lean_pt(np.array([0.0, side * (sw / 2 - r_upper), sh_z - 0.02 * H]))
        b.sphere(sj, r_upper * 1.25, top)
        elbow_p = sj + upper * (lean_rot @ _limb_dir(shoulder[i], 0.06, side))
        fore_abd = -0.1 if pose == "carry" else 0.0  # forearms turn in under the carton
        wrist = elbow_p + fore * (lean_rot @ _limb_dir(shoulder[i] + elbow[i], fore_abd, side))
        b.rod(sj, elbow_p, r_upper, top, sections=10)
        b.rod(elbow_p, wrist, r_fore, "skin" if short_sleeves else top, sections=10)
        b.sphere(wrist + (wrist - elbow_p) * 0.25, 0.04 * s, "skin")
    if pose == "carry":
        # the carton rests on both forearms in front of the chest
        hand_z = float(np.mean([sh_z - 0.02 * H - upper * np.cos(shoulder[0])]))
        front = dp / 2 + box[0] / 2 + 0.02
        b.box(
            (front, 0.0, hand_z + box[2] / 2 - 0.02),
            (box[0], min(box[1], sw - 0.04), box[2]),
            "cardboard",
        )
    return b.build(0, f"person/{pose}/{bs.name}")
