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


@dataclass(frozen=True, slots=True)
class _Draws:
    """Every random choice of one person, drawn before the phase is used.

    Lengths in metres, angles in radians; ``scale`` is the stature over the shape's.
    """

    stature: float
    scale: float
    shoulder_w: float
    hip_w: float
    depth: float
    girth: float
    stride: float  # hip swing amplitude (step length 0.5-0.75 m)
    phase: float  # walking phase when none is given
    stance: np.ndarray  # (2,) standing leg pitch
    spread: np.ndarray  # (2,) standing leg abduction
    gesture: int  # standing arms: 0 hanging, 1 in front, 2 one hand up, 3 behind the back
    arm_jitter: np.ndarray  # (4,) shoulder L, R and elbow L, R offsets
    carton: np.ndarray  # (3,) carried carton size (x, y, z)
    top: str  # material of the torso and sleeves
    legs: str  # material of the trousers
    headgear: int  # 0 hair, 1 cap / helmet, 2 short hair
    lean: float  # forward lean of the upper body
    short_sleeves: bool


def _draw(rng: np.random.Generator, bs: BodyShape) -> _Draws:
    """Draw a person of body shape ``bs`` (sizes jittered by +-3 %, stature 1.52-1.93 m)."""
    jitter = rng.uniform(0.97, 1.03)
    H = float(np.clip(bs.height * jitter, 1.52, 1.93))
    s = H / bs.height
    sw, hw, dp, g = bs.shoulder_w * s, bs.hip_w * s, bs.depth * s, bs.girth
    return _Draws(
        stature=H,
        scale=s,
        shoulder_w=sw,
        hip_w=hw,
        depth=dp,
        girth=g,
        stride=rng.uniform(0.26, 0.40),
        phase=rng.random(),
        stance=rng.uniform(-0.12, 0.12, 2),
        spread=rng.uniform(0.0, 0.12, 2),
        gesture=int(rng.integers(4)),
        arm_jitter=rng.uniform(-0.1, 0.1, 4),
        carton=rng.uniform([0.28, 0.30, 0.18], [0.48, 0.45, 0.38]),
        top=str(rng.choice(["cloth", "cloth_dark", "hi_vis", "cloth"])),
        legs=str(rng.choice(["cloth_dark", "cloth"])),
        headgear=int(rng.integers(3)),
        lean=rng.uniform(0.0, 0.06),
        short_sleeves=bool(rng.random() < 0.3),
    )


@dataclass(frozen=True, slots=True)
class _Joints:
    """Joint angles of one pose, rad; each array is (2,) for the left and right limb."""

    hip: np.ndarray  # leg pitch, forward positive
    knee: np.ndarray  # knee flexion
    abduct_leg: np.ndarray  # leg abduction
    shoulder: np.ndarray  # arm pitch
    elbow: np.ndarray  # elbow flexion
    lean: float  # forward lean of the upper body


# Standing arm gestures: (shoulder L, R), (elbow L, R) before the per-person jitter.
_GESTURES: tuple[tuple[tuple[float, float], tuple[float, float]], ...] = (
    ((0.05, -0.05), (0.15, 0.2)),  # arms hanging
    ((0.25, 0.3), (1.3, 1.4)),  # hands in front (tablet / phone)
    ((0.4, 0.0), (2.3, 0.2)),  # one hand up to the face
    ((-0.3, -0.3), (0.9, 0.9)),  # hands behind the back
)


def _joints(d: _Draws, pose: str, phase: float | None) -> _Joints:
    """The joint angles of ``pose`` (standing gesture, or the walking cycle at ``phase``)."""
    jit = d.arm_jitter
    if pose == "stand":
        shoulder, elbow = (np.array(v) for v in _GESTURES[d.gesture])
        return _Joints(
            hip=d.stance,
            knee=np.abs(d.stance) * 0.3 + 0.02,
            abduct_leg=d.spread,
            shoulder=shoulder + jit[:2],
            elbow=elbow + jit[2:],
            lean=d.lean * 0.3,
        )
    p = d.phase if phase is None else float(phase)
    # carrying a load shortens the step
    hip, knee, shoulder, elbow = _walk_angles(p, d.stride * (0.8 if pose == "carry" else 1.0))
    if pose == "carry":
        shoulder = np.array([0.35, 0.35]) + jit[:2] * 0.3
        elbow = np.array([1.25, 1.25]) + jit[2:] * 0.3
    return _Joints(hip, knee, np.array([0.02, 0.02]), shoulder, elbow, d.lean)


@dataclass(frozen=True, slots=True)
class _Skeleton:
    """Segment lengths and radii (m) of a person of stature H, and the upper body's lean."""

    hip_z: float  # hip joint height, 0.52 H
    thigh: float
    shank: float
    upper: float  # upper arm
    fore: float  # forearm
    sh_z: float  # shoulder height, 0.818 H
    lean_rot: np.ndarray  # (3, 3) rotation of the upper body about the hips
    r_thigh: float
    r_shank: float
    r_upper: float
    r_fore: float

    @classmethod
    def of(cls, d: _Draws, lean: float) -> _Skeleton:
        """The skeleton of ``d`` with the upper body leaning forward by ``lean`` rad."""
        H, g, s = d.stature, d.girth, d.scale
        return cls(
            hip_z=0.52 * H,
            thigh=0.245 * H,
            shank=0.246 * H,
            upper=0.186 * H,
            fore=0.146 * H,
            sh_z=0.818 * H,
            lean_rot=rot_y(lean),
            r_thigh=0.075 * g * s,
            r_shank=0.052 * g * s,
            r_upper=0.045 * g * s,
            r_fore=0.036 * g * s,
        )

    def lean_pt(self, p: np.ndarray) -> np.ndarray:
        """(3,) point ``p`` of the upper body, leant about the hip height."""
        hip = np.array([0.0, 0.0, self.hip_z])
        return self.lean_rot @ (p - hip) + np.array([0.0, 0.0, self.hip_z])


def _add_legs(b: MeshBuilder, d: _Draws, j: _Joints, sk: _Skeleton) -> None:
    """Thighs, knees, shanks and feet of both legs (pelvis centre at x = y = 0)."""
    H = d.stature
    for i, side in enumerate((1, -1)):  # left (+y), right
        hj = np.array([0.0, side * (d.hip_w / 2 - sk.r_thigh), sk.hip_z])
        knee_p = hj + sk.thigh * _limb_dir(j.hip[i], j.abduct_leg[i], side)
        ankle = knee_p + sk.shank * _limb_dir(j.hip[i] - j.knee[i], j.abduct_leg[i], side)
        b.rod(hj, knee_p, sk.r_thigh, d.legs, sections=10)
        b.sphere(knee_p, sk.r_thigh * 0.85, d.legs)
        b.rod(knee_p, ankle, sk.r_shank, d.legs, sections=10)
        foot_pitch = -0.6 * (j.hip[i] - j.knee[i])  # toes down at toe-off, up at heel strike
        foot_c = ankle + rot_y(foot_pitch) @ np.array([0.03 * H, 0.0, -0.03])
        b.box(foot_c, (0.15 * H, 0.095 * d.girth, 0.07), "dark_plastic", rotation=rot_y(foot_pitch))


def _add_torso_and_head(b: MeshBuilder, d: _Draws, sk: _Skeleton) -> None:
    """Pelvis, chest (an elliptic frustum), neck, head and hair or a cap."""
    H, s, lean_rot, hip_z = d.stature, d.scale, sk.lean_rot, sk.hip_z
    b.cylinder(
        sk.lean_pt(np.array([0.0, 0.0, hip_z + 0.03])),
        d.depth / 2 * 0.95,
        0.16 * H * 0.6,
        d.legs,
        sections=16,
        radius_y=d.hip_w / 2,
    )
    chest_lo, chest_hi = hip_z + 0.06 * H, sk.sh_z + 0.01 * H
    b.cylinder(
        lean_rot @ np.array([0.0, 0.0, (chest_lo + chest_hi) / 2 - hip_z]) + (0, 0, hip_z),
        d.depth / 2,
        chest_hi - chest_lo,
        d.top,
        sections=16,
        rotation=lean_rot,
        radius_y=d.shoulder_w / 2 - sk.r_upper * 1.6,
        taper=1.12,
    )
    neck = sk.lean_pt(np.array([0.0, 0.0, sk.sh_z + 0.035 * H]))
    b.rod(sk.lean_pt(np.array([0.0, 0.0, sk.sh_z])), neck, 0.055 * s, "skin")
    head_c = sk.lean_pt(np.array([0.01, 0.0, H - 0.065 * H]))
    b.sphere(head_c, (0.1 * s, 0.078 * s, 0.115 * s), "skin", fine=True)
    if d.headgear == 0:
        b.sphere(head_c + np.array([-0.015, 0, 0.03]), (0.095 * s, 0.08 * s, 0.09 * s), "hair")
    elif d.headgear == 1:
        b.sphere(head_c + np.array([-0.005, 0, 0.045]), (0.105 * s, 0.088 * s, 0.075 * s), "hi_vis")


def _add_arms(b: MeshBuilder, d: _Draws, j: _Joints, sk: _Skeleton, pose: str) -> None:
    """Shoulders, upper arms, forearms (bare with short sleeves) and hands."""
    H = d.stature
    for i, side in enumerate((1, -1)):
        sj = sk.lean_pt(np.array([0.0, side * (d.shoulder_w / 2 - sk.r_upper), sk.sh_z - 0.02 * H]))
        b.sphere(sj, sk.r_upper * 1.25, d.top)
        elbow_p = sj + sk.upper * (sk.lean_rot @ _limb_dir(j.shoulder[i], 0.06, side))
        fore_abd = -0.1 if pose == "carry" else 0.0  # forearms turn in under the carton
        wrist = elbow_p + sk.fore * (
            sk.lean_rot @ _limb_dir(j.shoulder[i] + j.elbow[i], fore_abd, side)
        )
        b.rod(sj, elbow_p, sk.r_upper, d.top, sections=10)
        b.rod(elbow_p, wrist, sk.r_fore, "skin" if d.short_sleeves else d.top, sections=10)
        b.sphere(wrist + (wrist - elbow_p) * 0.25, 0.04 * d.scale, "skin")


def _add_carton(b: MeshBuilder, d: _Draws, j: _Joints, sk: _Skeleton) -> None:
    """The carried carton, resting on both forearms in front of the chest."""
    box = d.carton
    hand_z = float(np.mean([sk.sh_z - 0.02 * d.stature - sk.upper * np.cos(j.shoulder[0])]))
    front = d.depth / 2 + box[0] / 2 + 0.02
    b.box(
        (front, 0.0, hand_z + box[2] / 2 - 0.02),
        (box[0], min(box[1], d.shoulder_w - 0.04), box[2]),
        "cardboard",
    )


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
    draws = _draw(rng, bs)  # every random draw happens here, before the phase is used
    b = MeshBuilder(rng)  # then the materials' reflectivities, part by part
    joints = _joints(draws, pose, phase)
    skeleton = _Skeleton.of(draws, joints.lean)
    _add_legs(b, draws, joints, skeleton)
    _add_torso_and_head(b, draws, skeleton)
    _add_arms(b, draws, joints, skeleton, pose)
    if pose == "carry":
        _add_carton(b, draws, joints, skeleton)
    return b.build(0, f"person/{pose}/{bs.name}")
