"""Procedural furniture and logistics objects, and unlabelled clutter.

Each ``make_*`` function draws real-world dimensions (the catalogue's range, see
``coopmap.classes``) and varying parts from ``rng`` and returns an Asset in its object
frame (+x heading = length l, +y = width w, z up, standing on z = 0).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from coopmap.sim.assets.base import Asset, MeshBuilder, rot_y, rot_z, sample_dims

__all__ = [
    "CLUTTER",
    "OBJECT_VARIANTS",
    "TALL_CLUTTER",
    "make_cart",
    "make_chair",
    "make_clutter",
    "make_pallet_box",
    "make_pallet_jack",
    "make_table",
    "make_trash_bin",
    "make_trash_can",
]


# --- 1 trash_bin ----------------------------------------------------------------------------


def make_trash_bin(rng: np.random.Generator, variant: str) -> Asset:
    """Office / pedal waste bin, 0.38-0.52 m high: round, square or pedal (with lid)."""
    w, _, h = sample_dims(1, rng)
    b = MeshBuilder(rng)
    mat = str(rng.choice(["plastic", "metal", "dark_plastic"]))
    taper = rng.uniform(1.0, 1.15)
    if variant == "round":
        r = (w / 2 - 0.005) / taper
        b.cylinder((0, 0, h / 2 - 0.01), r, h - 0.02, mat, sections=20, taper=taper)
        b.cylinder((0, 0, h - 0.01), w / 2, 0.02, mat, sections=20)  # rim
    elif variant == "square":
        l_ = rng.uniform(0.30, 0.52)
        sx, sy = (l_ - 0.01) / taper, (w - 0.01) / taper
        b.box((0, 0, h / 2 - 0.01), (sx, sy, h - 0.02), mat, taper=taper)
        b.box((0, 0, h - 0.01), (l_, w, 0.02), mat)
    else:  # pedal: round metal body, domed lid, pedal at the front
        r = rng.uniform(0.155, 0.235)
        h = max(h, 0.40)
        b.cylinder((0, 0, 0.02), r - 0.01, 0.04, "dark_plastic", sections=20)  # base ring
        b.cylinder((0, 0, (h - 0.04) / 2), r, h - 0.06, "metal", sections=20)
        b.cylinder((0, 0, h - 0.04), r + 0.005, 0.04, "metal", sections=20, taper=0.9)  # lid
        b.box((r + 0.02, 0, 0.03), (0.05, 0.09, 0.02), "dark_plastic")
    return b.build(1, f"trash_bin/{variant}")


# --- 2 chair --------------------------------------------------------------------------------


def make_chair(rng: np.random.Generator, variant: str) -> Asset:
    """Office swivel chair: five-star base on casters, gas lift, seat, backrest, armrests.

    Variants: ``office_armrests``, ``office_plain`` (no armrests), ``office_highback``
    (armrests and a headrest).
    """
    b = MeshBuilder(rng)
    base_r = rng.uniform(0.27, 0.33)  # star radius to the caster centre
    seat_h = rng.uniform(0.42, 0.55)
    seat_w = rng.uniform(0.46, 0.54)
    seat_d = rng.uniform(0.44, 0.52)
    height = rng.uniform(1.2, 1.33) if variant == "office_highback" else rng.uniform(0.98, 1.32)
    head = 0.145 if variant == "office_highback" else 0.0  # headrest above the pad
    tilt = rng.uniform(0.05, 0.25)  # backrest recline, rad
    swivel = rng.uniform(0, 2 * np.pi)  # the star turns freely under the seat
    frame = str(rng.choice(["dark_metal", "metal", "dark_plastic"]))
    cloth = "cloth"
    # the reclined back must not reach further back than 0.72 m from the front-most part
    star_x = base_r * np.cos(swivel + 2 * np.pi * np.arange(5) / 5) + 0.028
    front = max(0.02 + seat_d / 2, star_x.max())
    bx = 0.02 - seat_d / 2 - 0.04  # backrest support bar
    for _ in range(2):
        back_h = max((height - seat_h - 0.10) / np.cos(tilt) - head, 0.3)
        sin_max = (bx - 0.04 + 0.72 - front) / (0.10 + back_h + head)
        tilt = min(tilt, float(np.arcsin(np.clip(sin_max, 0.0, 1.0))))
    # five-star base: arms from the hub, a caster under each tip
    for k in range(5):
        a = swivel + 2 * np.pi * k / 5
        tip = np.array([base_r * np.cos(a), base_r * np.sin(a)])
        b.box(
            (tip[0] / 2, tip[1] / 2, 0.085),
            (base_r, 0.045, 0.035),
            frame,
            rotation=rot_z(a),
        )
        b.cylinder(
            (tip[0], tip[1], 0.035),
            0.028,
            0.022,
            "dark_plastic",
            sections=8,
            rotation=rot_z(a) @ np.array([[1, 0, 0], [0, 0, -1], [0, 1, 0]]),
        )
        b.box((tip[0], tip[1], 0.065), (0.03, 0.03, 0.03), "dark_plastic")
    b.cylinder((0, 0, 0.09), 0.045, 0.06, frame, sections=12)  # hub
    b.cylinder((0, 0, (0.12 + seat_h - 0.06) / 2), 0.025, seat_h - 0.06 - 0.12, "metal", 12)
    b.cylinder((0, 0, seat_h - 0.07), 0.035, 0.04, "dark_plastic", sections=12)
    # seat, front at +x
    b.box((0.02, 0, seat_h - 0.03), (seat_d, seat_w, 0.07), cloth)
    b.box((0.02, 0, seat_h - 0.075), (seat_d * 0.6, seat_w * 0.5, 0.03), "dark_plastic")
    # backrest: support bar then the pad, reclined backwards (towards -x)
    b.box((bx, 0, seat_h + 0.02), (0.04, 0.06, 0.14), frame)
    pad_c = np.array(
        [bx - np.sin(tilt) * (0.10 + back_h / 2), 0, seat_h + 0.10 + np.cos(tilt) * back_h / 2]
    )
    b.box(pad_c, (0.07, seat_w * rng.uniform(0.85, 1.0), back_h), cloth, rotation=rot_y(-tilt))
    if variant == "office_highback":
        hc = pad_c + np.array([-np.sin(tilt), 0, np.cos(tilt)]) * (back_h / 2 + 0.08)
        b.box(hc, (0.06, seat_w * 0.55, 0.13), cloth, rotation=rot_y(-tilt))
    if variant in ("office_armrests", "office_highback"):
        arm_h = rng.uniform(0.18, 0.25)
        for s in (-1, 1):
            y = s * (seat_w / 2 + 0.03)
            b.box((0.0, y, seat_h + arm_h / 2 - 0.03), (0.04, 0.03, arm_h), frame)
            b.box((0.03, y, seat_h + arm_h - 0.01), (0.26, 0.07, 0.035), "dark_plastic")
    return b.build(2, f"chair/{variant}")


# --- 3 pallet_box ---------------------------------------------------------------------------


def _euro_pallet(b: MeshBuilder, length: float, width: float) -> float:
    """Add an EPAL-style pallet (boards along x, 9 blocks, gaps between); return its height.

    Top deck: 5 boards (3 wide, 2 narrow); 3 cross stringer boards; 9 blocks; 3 bottom
    boards. A 1.2 x 0.8 m EUR 1 has 144 mm total height.
    """
    t = 0.022  # board thickness
    hb = 0.078  # block height
    wood = "wood"
    bw = [0.145, 0.100, 0.145, 0.100, 0.145] if width < 0.9 else [0.145, 0.145, 0.145, 0.145, 0.145]
    ys = np.linspace(-width / 2 + bw[0] / 2, width / 2 - bw[-1] / 2, 5)
    z_top = t + hb + t + t / 2
    for y, w in zip(ys, bw, strict=True):
        b.box((0, y, z_top), (length, w, t), wood)
    xs = (-length / 2 + 0.0725, 0.0, length / 2 - 0.0725)
    for x in xs:  # stringer boards across the pallet
        b.box((x, 0, t + hb + t / 2), (0.145, width, t), wood)
    yb = (-width / 2 + 0.05, 0.0, width / 2 - 0.05)
    for x in xs:
        for y in yb:
            b.box((x, y, t + hb / 2), (0.145, 0.10 if y else 0.145, hb), wood)
    for y, w in zip(yb, (0.10, 0.145, 0.10), strict=True):
        b.box((0, y, t / 2), (length, w, t), wood)
    return 3 * t + hb


def make_pallet_box(rng: np.random.Generator, variant: str) -> Asset:
    """A pallet with a load on it, 0.8-1.4 m high.

    Variants: ``carton`` (one large corrugated box), ``stacked`` (layers of cartons,
    possibly shifted), ``wrapped`` (a stretch-foil wrapped load), ``crate`` (a wooden crate
    with slats). The pallet is a EUR 1 (1.2 x 0.8 m) or, for some, a EUR 2 (1.2 x 1.0 m).
    """
    b = MeshBuilder(rng)
    # EUR 1 (1.2 x 0.8 m) mostly, sometimes EUR 2 (1.2 x 1.0 m); +-1 cm wood tolerance
    width = (0.8 if rng.random() < 0.8 else 1.0) + rng.uniform(-0.01, 0.01)
    length = 1.2 + rng.uniform(-0.01, 0.01)
    hp = _euro_pallet(b, length, width)
    h_total = rng.uniform(0.80, 1.38)
    lh = h_total - hp  # load height
    ll = rng.uniform(0.9, 1.19)
    lw = rng.uniform(0.6, width - 0.01)
    dx, dy = rng.uniform(-1, 1, 2) * np.array([length - ll, width - lw]) / 2
    if variant == "carton":
        b.box((dx, dy, hp + lh / 2), (ll, lw, lh), "cardboard")
        b.box((dx, dy, hp + lh - 0.002), (ll * 0.98, 0.05, 0.006), "plastic")  # tape
    elif variant == "stacked":
        nx, ny = int(rng.integers(1, 4)), int(rng.integers(1, 3))
        nz = int(rng.integers(2, 5))
        cx, cy, cz = ll / nx, lw / ny, lh / nz
        top_missing = rng.random(nx * ny) < 0.3
        top_missing[int(rng.integers(nx * ny))] = False  # the top layer is never empty
        for k in range(nz):
            for i in range(nx):
                for j in range(ny):
                    if k == nz - 1 and k > 0 and top_missing[i * ny + j]:
                        continue
                    jit = rng.uniform(-0.01, 0.01, 2)
                    b.box(
                        (
                            dx - ll / 2 + (i + 0.5) * cx + jit[0],
                            dy - lw / 2 + (j + 0.5) * cy + jit[1],
                            hp + (k + 0.5) * cz,
                        ),
                        (cx - 0.01, cy - 0.01, cz - 0.004),
                        "cardboard",
                    )
    elif variant == "wrapped":
        b.box((0, 0, hp + lh / 2), (length - 0.02, width - 0.02, lh), "foil")
        b.box((0, 0, hp + lh + 0.01), (length * 0.9, width * 0.9, 0.02), "cardboard")
    else:  # crate: wooden slat crate
        b.box((0, 0, hp + lh / 2), (length - 0.04, width - 0.04, lh - 0.02), "cardboard")
        n = int(rng.integers(3, 6))
        for k in range(n):
            z = hp + (k + 0.5) * lh / n
            for s in (-1, 1):
                b.box((0, s * (width / 2 - 0.01), z), (length, 0.02, 0.09), "wood")
                b.box((s * (length / 2 - 0.01), 0, z), (0.02, width, 0.09), "wood")
        b.box((0, 0, hp + lh - 0.01), (length, width, 0.02), "wood")
    return b.build(3, f"pallet_box/{variant}")


# --- 4 table --------------------------------------------------------------------------------


def make_table(rng: np.random.Generator, variant: str) -> Asset:
    """Work / office table, 0.7-0.9 m high, top 0.8-2.0 x 0.6-1.0 m.

    Variants: ``four_legs`` (legs at the corners and an apron), ``frame`` (two T-legs
    with floor bars and a cross beam, the office desk), ``workbench`` (square steel legs,
    a lower shelf).
    """
    w, l_, h = sample_dims(4, rng)
    b = MeshBuilder(rng)
    top_t = rng.uniform(0.025, 0.045)
    top_mat = str(rng.choice(["wood", "plastic", "painted_metal"]))
    leg_mat = str(rng.choice(["metal", "painted_metal", "dark_metal"]))
    b.box((0, 0, h - top_t / 2), (l_, w, top_t), top_mat)
    leg_h = h - top_t
    if variant == "four_legs":
        lr = rng.uniform(0.02, 0.035)
        inset = lr + rng.uniform(0.005, 0.05)
        for sx in (-1, 1):
            for sy in (-1, 1):
                b.cylinder(
                    (sx * (l_ / 2 - inset), sy * (w / 2 - inset), leg_h / 2),
                    lr,
                    leg_h,
                    leg_mat,
                    sections=12,
                )
        b.box((0, 0, leg_h - 0.04), (l_ - 2 * inset, w - 2 * inset, 0.08), leg_mat)  # apron
    elif variant == "frame":
        for sx in (-1, 1):
            x = sx * (l_ / 2 - rng.uniform(0.05, 0.12))
            b.box((x, 0, leg_h / 2), (0.06, 0.06, leg_h), leg_mat)
            b.box((x, 0, 0.02), (0.07, w * 0.95, 0.04), leg_mat)  # floor bar
            b.box((x, 0, leg_h - 0.03), (0.05, w * 0.85, 0.05), leg_mat)
        b.box((0, -w * 0.3, leg_h - 0.05), (l_ * 0.8, 0.04, 0.06), leg_mat)
    else:  # workbench
        for sx in (-1, 1):
            for sy in (-1, 1):
                b.box(
                    (sx * (l_ / 2 - 0.04), sy * (w / 2 - 0.04), leg_h / 2),
                    (0.05, 0.05, leg_h),
                    leg_mat,
                )
        sh = rng.uniform(0.12, 0.25)
        b.box((0, 0, sh), (l_ - 0.04, w - 0.04, 0.025), top_mat)
        b.box((0, 0, leg_h - 0.05), (l_ - 0.06, w - 0.06, 0.1), leg_mat)
        b.box((-l_ / 2 + 0.03, 0, leg_h - 0.15), (0.02, w - 0.08, 0.2), leg_mat)  # back panel
    return b.build(4, f"table/{variant}")


# --- 5 trash_can ----------------------------------------------------------------------------


def make_trash_can(rng: np.random.Generator, variant: str) -> Asset:
    """Large waste container, 1.1-1.4 m high.

    Variants: ``wheelie`` (a 240 l wheeled bin with lid, handle and two wheels at the
    back), ``round_tall`` (a cylindrical bin with a domed lid), ``sorting`` (a square
    column bin with an insert opening).
    """
    w, l_, h = sample_dims(5, rng)
    b = MeshBuilder(rng)
    col = str(rng.choice(["plastic", "dark_plastic", "painted_metal"]))
    if variant == "wheelie":
        wr = 0.10
        body_l = l_ - 0.06
        b.box((0.02, 0, (h - 0.06) / 2 + 0.03), (body_l * 0.9, w * 0.9, h - 0.09), col, taper=1.1)
        b.box((0.0, 0, h - 0.03), (l_ - 0.02, w, 0.05), col)  # lid
        b.rod((-l_ / 2 + 0.01, -w * 0.4, h - 0.08), (-l_ / 2 + 0.01, w * 0.4, h - 0.08), 0.015, col)
        for s in (-1, 1):
            b.wheel((-l_ / 2 + wr, s * (w / 2 - 0.04), wr), wr, 0.05)
        b.rod((-l_ / 2 + wr, -w / 2 + 0.06, wr), (-l_ / 2 + wr, w / 2 - 0.06, wr), 0.01, "metal")
    elif variant == "round_tall":
        r = min(w, l_) / 2
        b.cylinder((0, 0, (h - 0.1) / 2), r - 0.01, h - 0.1, col, sections=20, taper=1.0)
        b.cylinder((0, 0, h - 0.1 + 0.02), r, 0.04, col, sections=20)
        b.sphere((0, 0, h - 0.08), (r * 0.95, r * 0.95, 0.08), col)
    else:  # sorting column
        b.box((0, 0, h / 2), (l_ - 0.02, w - 0.02, h), col)
        b.box((l_ / 2 - 0.005, 0, h * 0.75), (0.01, w * 0.5, 0.18), "dark_plastic")
        b.box((0, 0, h - 0.01), (l_, w, 0.02), "metal")
    return b.build(5, f"trash_can/{variant}")


# --- 6 cart ---------------------------------------------------------------------------------


def _casters(b: MeshBuilder, l_: float, w: float, r: float) -> None:
    for sx in (-1, 1):
        for sy in (-1, 1):
            x, y = sx * (l_ / 2 - 0.07), sy * (w / 2 - 0.06)
            b.wheel((x, y, r), r, 0.035)
            b.box((x, y, 2 * r + 0.02), (0.05, 0.05, 0.04), "metal")


@dataclass(frozen=True, slots=True)
class _CartFrame:
    """The sizes every cart variant builds on: extents, deck height and frame material (m)."""

    w: float  # across (y)
    l_: float  # along the heading (x)
    h: float  # overall height, to the top of the handle
    deck_z: float  # the lowest deck, above the casters
    frame: str  # material of posts and handle


def _cart_shelf(b: MeshBuilder, rng: np.random.Generator, c: _CartFrame) -> None:
    """2-3 shelves on four corner posts, a push handle at -x, sometimes a load."""
    w, l_, h, deck_z, frame = c.w, c.l_, c.h, c.deck_z, c.frame
    n = int(rng.integers(2, 4))
    top = h - 0.06
    for k in range(n):
        z = deck_z + (top - deck_z) * k / max(n - 1, 1)
        b.box(
            (0, 0, z), (l_ - 0.06, w, 0.03), str(rng.choice(["plastic", "painted_metal", "wood"]))
        )
    for sx in (-1, 1):
        for sy in (-1, 1):
            b.box(
                (sx * (l_ / 2 - 0.05), sy * (w / 2 - 0.02), (deck_z + top) / 2),
                (0.03, 0.03, top - deck_z + 0.03),
                frame,
            )
    # push handle at -x, protruding slightly
    b.rod(
        (-l_ / 2 + 0.01, -w / 2 + 0.05, h - 0.02),
        (-l_ / 2 + 0.01, w / 2 - 0.05, h - 0.02),
        0.015,
        frame,
    )
    for sy in (-1, 1):
        b.rod(
            (-l_ / 2 + 0.05, sy * (w / 2 - 0.05), top),
            (-l_ / 2 + 0.01, sy * (w / 2 - 0.05), h - 0.02),
            0.012,
            frame,
        )
    if rng.random() < 0.6:  # some load on a shelf
        b.box((rng.uniform(-0.2, 0.2), 0, deck_z + 0.12), (0.35, w * 0.6, 0.2), "cardboard")


def _cart_platform(b: MeshBuilder, rng: np.random.Generator, c: _CartFrame) -> None:
    """A flat deck with a vertical U handle at -x, sometimes a load."""
    w, l_, h, deck_z, frame = c.w, c.l_, c.h, c.deck_z, c.frame
    b.box(
        (0.02, 0, deck_z),
        (l_ - 0.04, w, 0.04),
        str(rng.choice(["painted_metal", "wood", "plastic"])),
    )
    x = -l_ / 2 + 0.02
    for sy in (-1, 1):
        b.rod((x, sy * (w / 2 - 0.03), deck_z), (x, sy * (w / 2 - 0.03), h - 0.015), 0.015, frame)
    b.rod((x, -w / 2 + 0.03, h - 0.015), (x, w / 2 - 0.03, h - 0.015), 0.015, frame)
    b.rod((x, -w / 2 + 0.03, h * 0.6), (x, w / 2 - 0.03, h * 0.6), 0.012, frame)
    if rng.random() < 0.6:
        bh = rng.uniform(0.15, 0.5)
        b.box((0.1, 0, deck_z + 0.02 + bh / 2), (l_ * 0.6, w * 0.8, bh), "cardboard")


def _mesh_bar(
    b: MeshBuilder, p0: tuple[float, float, float], p1: tuple[float, float, float]
) -> None:
    """One 6 mm wire of a roll container's mesh."""
    b.rod(p0, p1, 0.006, "metal", sections=4)


def _cart_cage(b: MeshBuilder, rng: np.random.Generator, c: _CartFrame) -> None:
    """A roll container: a deck and wire-mesh sides (6 uprights, 5 rails) and back."""
    w, l_, top, deck_z = c.w, c.l_, c.h, c.deck_z
    b.box((0, 0, deck_z), (l_ - 0.04, w, 0.04), c.frame)
    for sy in (-1, 1):
        y = sy * (w / 2 - 0.01)
        for k in range(6):
            x = -l_ / 2 + 0.03 + (l_ - 0.06) * k / 5
            _mesh_bar(b, (x, y, deck_z), (x, y, top - 0.01))
        for k in range(5):
            z = deck_z + (top - deck_z) * (k + 1) / 5 - 0.01
            _mesh_bar(b, (-l_ / 2 + 0.03, y, z), (l_ / 2 - 0.03, y, z))
    for k in range(5):
        y = -w / 2 + w * (k + 0.5) / 5
        _mesh_bar(b, (-l_ / 2 + 0.03, y, deck_z), (-l_ / 2 + 0.03, y, top - 0.01))
    b.box((-l_ / 2 + 0.03, 0, top - 0.01), (0.02, w, 0.02), "metal")


_CART_VARIANTS: dict[str, Callable[[MeshBuilder, np.random.Generator, _CartFrame], None]] = {
    "shelf": _cart_shelf,
    "platform": _cart_platform,
    "cage": _cart_cage,
}


def make_cart(rng: np.random.Generator, variant: str) -> Asset:
    """Shop-floor trolley on four casters with a push handle, 0.95-1.25 m high.

    Variants: ``shelf`` (corner posts and 2-3 shelves), ``platform`` (a flat deck and a
    vertical U handle at one end), ``cage`` (a wire-mesh roll container).
    """
    w, l_, h = sample_dims(6, rng)
    b = MeshBuilder(rng)
    r = rng.uniform(0.05, 0.08)
    frame = str(rng.choice(["metal", "painted_metal"]))
    _casters(b, l_ - 0.02, w, r)
    build = _CART_VARIANTS.get(variant, _cart_cage)
    build(b, rng, _CartFrame(w, l_, h, 2 * r + 0.06, frame))
    return b.build(6, f"cart/{variant}")


# --- 7 pallet_jack --------------------------------------------------------------------------


def make_pallet_jack(rng: np.random.Generator, variant: str) -> Asset:
    """Hand pallet truck: two forks, pump body with steering wheels, tiller with grip.

    The forks point along +x. Variants: ``manual`` (a thin tiller on the hydraulic pump),
    ``electric`` (a battery / drive housing and a tiller head with controls).
    """
    b = MeshBuilder(rng)
    fork_l = rng.uniform(1.10, 1.22) if variant == "manual" else rng.uniform(1.0, 1.2)
    length = rng.uniform(1.48, 1.80)  # overall, forks to the tiller grip
    outer_w = rng.uniform(0.50, 0.68)
    fork_w = 0.16
    fork_h = rng.uniform(0.075, 0.09) + (0.03 if rng.random() < 0.3 else 0.0)  # lowered / raised
    paint = str(rng.choice(["painted_metal", "painted_metal", "dark_metal"]))
    for s in (-1, 1):
        y = s * (outer_w - fork_w) / 2
        b.box((fork_l / 2, y, fork_h / 2 + 0.01), (fork_l, fork_w, fork_h - 0.01), paint)
        b.wheel((fork_l - 0.08, y, 0.04), 0.04, 0.07, "plastic")  # load rollers
    body_l = 0.22 if variant == "manual" else rng.uniform(0.32, 0.45)
    body_w = outer_w if variant == "manual" else outer_w + rng.uniform(0.0, 0.04)
    body_h = rng.uniform(0.25, 0.32) if variant == "manual" else rng.uniform(0.45, 0.7)
    b.box((-body_l / 2, 0, fork_h + 0.02), (body_l + 0.04, outer_w, 0.05), paint)
    if variant == "manual":
        b.cylinder((-0.1, 0, body_h / 2 + 0.05), 0.05, body_h, "metal", sections=12)  # pump
        b.wheel((-0.1, 0, 0.09), 0.09, 0.1)  # steering wheel
        pivot = np.array([-0.1, 0.0, body_h + 0.05])
    else:
        b.box((-body_l / 2, 0, body_h / 2 + 0.04), (body_l, body_w, body_h), paint)
        b.wheel((-body_l / 2, 0, 0.11), 0.11, 0.08)
        b.box((-body_l / 2, 0, body_h + 0.05), (body_l * 0.6, body_w * 0.6, 0.04), "dark_plastic")
        pivot = np.array([-body_l * 0.8, 0.0, body_h + 0.06])
    # tiller: from the pivot up and back, leaning from vertical so that the grip ends
    # the overall length
    target_h = rng.uniform(0.92, 1.25)
    rise = target_h - pivot[2] - 0.03
    lean = float(np.clip(np.arctan2(pivot[0] - (fork_l - length) - 0.02, rise), 0.0, 0.6))
    tl = rise / np.cos(lean)
    top = pivot + tl * np.array([-np.sin(lean), 0.0, np.cos(lean)])
    b.rod(pivot, top, 0.02, paint, sections=8)
    # loop grip across the top
    gw = rng.uniform(0.22, 0.3)
    b.rod(
        top + np.array([0, -gw / 2, 0]),
        top + np.array([0, gw / 2, 0]),
        0.02,
        "dark_plastic",
        sections=8,
    )
    for s in (-1, 1):
        b.rod(
            top + np.array([0, s * gw / 2, 0]),
            top + np.array([0.06, s * gw / 4, -0.1]),
            0.015,
            paint,
            sections=8,
        )
    if variant == "electric":
        b.box(top + np.array([0.02, 0, -0.02]), (0.1, 0.14, 0.06), "dark_plastic")
    return b.build(7, f"pallet_jack/{variant}")


# --- clutter --------------------------------------------------------------------------------


TALL_CLUTTER = ("pole", "bollard", "upright_pair", "tree", "fence", "door_frame", "sign_post")
"""Tall thin unlabelled things that a network could mistake for a person."""


def _tall_clutter(rng: np.random.Generator) -> Asset:
    """A pole, bollard, shelving upright pair, tree, fence panel, door frame or sign post."""
    kind = str(rng.choice(TALL_CLUTTER))
    b = MeshBuilder(rng)
    if kind == "pole":
        h, r = rng.uniform(1.6, 3.2), rng.uniform(0.03, 0.16)
        b.cylinder((0, 0, h / 2), r, h, str(rng.choice(["metal", "painted_metal", "concrete"])))
    elif kind == "bollard":
        h, r = rng.uniform(0.7, 1.3), rng.uniform(0.05, 0.14)
        b.cylinder((0, 0, h / 2), r, h, str(rng.choice(["painted_metal", "hi_vis", "metal"])))
        b.sphere((0, 0, h), r, "painted_metal")
    elif kind == "upright_pair":  # the front uprights of a shelving bay, with one beam
        h, gap = rng.uniform(1.8, 3.0), rng.uniform(0.6, 1.1)
        for y in (-gap / 2, gap / 2):
            b.box((0, y, h / 2), (0.08, 0.09, h), "painted_metal")
        b.box((0, 0, rng.uniform(0.3, 1.2)), (0.05, gap, 0.1), "painted_metal")
    elif kind == "tree":
        h, r = rng.uniform(1.8, 3.5), rng.uniform(0.05, 0.2)
        b.cylinder((0, 0, h / 2), r, h, "wood", taper=rng.uniform(0.6, 1.0))
        if rng.random() < 0.7:
            c = rng.uniform(0.4, 1.0)
            b.sphere((0, 0, h + c * 0.6), (c, c, c * 0.8), "cloth")
    elif kind == "fence":
        length, h = rng.uniform(1.0, 2.5), rng.uniform(1.0, 2.0)
        for x in np.linspace(-length / 2, length / 2, int(rng.integers(2, 5))):
            b.box((x, 0, h / 2), (0.05, 0.05, h), "metal")
        for z in (0.1, h - 0.05):
            b.box((0, 0, z), (length, 0.03, 0.04), "metal")
        for x in np.linspace(-length / 2, length / 2, int(length / 0.12)):
            b.box((x, 0, h / 2), (0.008, 0.008, h - 0.1), "metal")
    elif kind == "door_frame":
        w, h = rng.uniform(0.8, 1.6), rng.uniform(2.0, 2.6)
        for y in (-w / 2, w / 2):
            b.box((0, y, h / 2), (0.12, 0.08, h), "painted_metal")
        b.box((0, 0, h - 0.04), (0.12, w + 0.08, 0.08), "painted_metal")
    else:  # sign post: a pole with a panel at head height
        h = rng.uniform(1.6, 2.4)
        b.cylinder((0, 0, h / 2), 0.03, h, "metal")
        b.box((0, 0, h - 0.2), (0.03, rng.uniform(0.3, 0.6), rng.uniform(0.3, 0.5)), "hi_vis")
    return b.build(-1, f"clutter/{kind}", clamp=False)


def _carton(b: MeshBuilder, rng: np.random.Generator) -> None:
    """One carton, 0.2-0.9 x 0.2-0.7 x 0.15-0.8 m."""
    s = rng.uniform([0.2, 0.2, 0.15], [0.9, 0.7, 0.8])
    b.box((0, 0, s[2] / 2), s, "cardboard")


def _carton_stack(b: MeshBuilder, rng: np.random.Generator) -> None:
    """2-4 cartons stacked a little askew."""
    z = 0.0
    for _ in range(int(rng.integers(2, 5))):
        s = rng.uniform([0.3, 0.25, 0.15], [0.6, 0.5, 0.45])
        b.box(
            (rng.uniform(-0.05, 0.05), rng.uniform(-0.05, 0.05), z + s[2] / 2),
            s,
            "cardboard",
            rotation=rot_z(rng.uniform(-0.2, 0.2)),
        )
        z += s[2]


def _barrel(b: MeshBuilder, rng: np.random.Generator) -> None:
    """A 0.85-0.95 m barrel with two rolling hoops."""
    r, h = rng.uniform(0.25, 0.32), rng.uniform(0.85, 0.95)
    mat = str(rng.choice(["painted_metal", "plastic", "metal"]))
    b.cylinder((0, 0, h / 2), r, h, mat, sections=20)
    for z in (h / 3, 2 * h / 3):
        b.cylinder((0, 0, z), r + 0.01, 0.03, mat, sections=20)


def _crate(b: MeshBuilder, rng: np.random.Generator) -> None:
    """1-3 stacked plastic crates."""
    s = rng.uniform([0.4, 0.3, 0.25], [0.8, 0.6, 0.4])
    n = int(rng.integers(1, 4))
    for k in range(n):
        b.box(
            (0, 0, s[2] * (k + 0.5)), s * (1, 1, 0.95), str(rng.choice(["plastic", "dark_plastic"]))
        )


def _bucket(b: MeshBuilder, rng: np.random.Generator) -> None:
    """A tapered bucket, 0.25-0.4 m high."""
    r, h = rng.uniform(0.13, 0.2), rng.uniform(0.25, 0.4)
    b.cylinder((0, 0, h / 2), r, h, "plastic", sections=16, taper=1.2)


def _cone(b: MeshBuilder, rng: np.random.Generator) -> None:
    """A traffic cone on its square rubber foot."""
    h = rng.uniform(0.45, 0.75)
    b.box((0, 0, 0.015), (h * 0.55, h * 0.55, 0.03), "rubber")
    b.add("cone", (h * 0.2, h * 0.2, h), "plastic", (0, 0, h / 2 + 0.02), sections=16)


def _ibc(b: MeshBuilder, rng: np.random.Generator) -> None:
    """A 1000 l intermediate bulk container: pallet base, tank and a cage of rods."""
    tank_h = 1.0 + float(rng.uniform(-0.02, 0.02))
    b.box((0, 0, 0.075), (1.2, 1.0, 0.15), "painted_metal")
    b.box((0, 0, 0.15 + 0.5 * tank_h), (1.15, 0.95, tank_h), "plastic")
    for x in np.linspace(-0.58, 0.58, 5):
        b.rod((x, -0.5, 0.15), (x, -0.5, 0.15 + tank_h), 0.01, "metal", sections=4)
        b.rod((x, 0.5, 0.15), (x, 0.5, 0.15 + tank_h), 0.01, "metal", sections=4)


def _drum_pair(b: MeshBuilder, rng: np.random.Generator) -> None:
    """Two 200 l drums side by side."""
    r, h = 0.29, rng.uniform(0.85, 0.93)
    for x in (-r, r):
        b.cylinder((x, 0, h / 2), r - 0.005, h, "painted_metal", sections=20)


def _low_shelf(b: MeshBuilder, rng: np.random.Generator) -> None:
    """An open shelf, 0.6-1.6 m high, on four corner posts with 2-4 boards."""
    s = rng.uniform([0.8, 0.4, 0.6], [1.6, 0.6, 1.6])
    for sx in (-1, 1):
        for sy in (-1, 1):
            b.box(
                (sx * (s[0] / 2 - 0.02), sy * (s[1] / 2 - 0.02), s[2] / 2),
                (0.04, 0.04, s[2]),
                "metal",
            )
    for k in range(int(rng.integers(2, 5))):
        b.box((0, 0, 0.1 + (s[2] - 0.12) * k / 3), (s[0], s[1], 0.02), "painted_metal")


def _coil(b: MeshBuilder, rng: np.random.Generator) -> None:
    """A steel coil lying on a wooden skid (axis along y)."""
    r = rng.uniform(0.3, 0.55)
    b.box((0, 0, 0.05), (2 * r + 0.1, 0.6, 0.1), "wood")
    b.cylinder(
        (0, 0, 0.1 + r),
        r,
        rng.uniform(0.3, 0.8),
        "metal",
        sections=20,
        rotation=np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]]),
    )


CLUTTER: dict[str, Callable[[MeshBuilder, np.random.Generator], None]] = {
    "carton": _carton,
    "carton_stack": _carton_stack,
    "barrel": _barrel,
    "crate": _crate,
    "bucket": _bucket,
    "cone": _cone,
    "ibc": _ibc,
    "drum_pair": _drum_pair,
    "low_shelf": _low_shelf,
    "coil": _coil,
}
"""The low clutter kinds, in the order their names are drawn, and their part builders."""


def make_clutter(rng: np.random.Generator, tall_p: float = 0.0) -> Asset:
    """An unlabelled thing on the floor (class_id -1): boxes, barrels, crates, bins, cones.

    Sizes span 0.2-2 m so that "something stands on the floor" is no shortcut for "a
    labelled object". With probability ``tall_p`` it is one of :data:`TALL_CLUTTER`
    instead (no extra random draw when ``tall_p`` is 0); else one of :data:`CLUTTER`.
    """
    if tall_p > 0 and rng.random() < tall_p:
        return _tall_clutter(rng)
    kind = str(rng.choice(list(CLUTTER)))
    b = MeshBuilder(rng)
    CLUTTER[kind](b, rng)
    return b.build(-1, f"clutter/{kind}", clamp=False)


OBJECT_VARIANTS: dict[int, tuple[tuple[str, ...], Callable[[np.random.Generator, str], Asset]]] = {
    1: (("round", "square", "pedal"), make_trash_bin),
    2: (("office_armrests", "office_plain", "office_highback"), make_chair),
    3: (("carton", "stacked", "wrapped", "crate"), make_pallet_box),
    4: (("four_legs", "frame", "workbench"), make_table),
    5: (("wheelie", "round_tall", "sorting"), make_trash_can),
    6: (("shelf", "platform", "cage"), make_cart),
    7: (("manual", "electric"), make_pallet_jack),
}
"""Class id -> (variant names, builder(rng, variant))."""
