"""The static industrial hall: floor, walls, pallet racks and pillars (class_id -1).

Unlike the object assets, the hall's meshes are in the WORLD frame: the hall covers
x in [-size_x / 2, size_x / 2], y in [-size_y / 2, size_y / 2] (metres), the floor's top
is the plane z = 0. Racks stand along the two long walls (and, in larger halls, as a
free-standing double row), pillars stand on a regular grid between them.
"""

from __future__ import annotations

import numpy as np

from coopmap.errors import SimulationError
from coopmap.sim.assets.base import Asset, MeshBuilder

__all__ = ["make_hall"]

WALL_T = 0.25  # wall thickness, m
RACK_DEPTH = 1.1  # pallet rack depth, m (EUR pallets stored lengthwise across)
BAY = 2.7  # rack bay width between uprights, m


def _rack(
    rng: np.random.Generator, x0: float, x1: float, y: float, facing: int, max_h: float
) -> Asset:
    """A pallet rack row from x0 to x1 with its front face at ``y`` facing ``facing`` (+-1)."""
    b = MeshBuilder(rng)
    height = rng.uniform(3.0, min(5.0, max_h))
    levels = int(rng.integers(2, 4))
    n_bays = max(int((x1 - x0) // BAY), 1)
    x_up = np.linspace(x0, x0 + n_bays * BAY, n_bays + 1)
    yc = y - facing * RACK_DEPTH / 2  # rack centre line (behind its front)
    upright = "painted_metal"
    for x in x_up:
        for dy in (-RACK_DEPTH / 2 + 0.05, RACK_DEPTH / 2 - 0.05):
            b.box((x, yc + dy, height / 2), (0.09, 0.1, height), upright)
        b.box((x, yc, 0.3), (0.04, RACK_DEPTH - 0.1, 0.04), upright)  # frame bracing
        b.box((x, yc, height * 0.6), (0.04, RACK_DEPTH - 0.1, 0.04), upright)
    level_z = np.linspace(rng.uniform(0.9, 1.4), height - 0.4, levels)
    beam = "painted_metal"
    for z in level_z:
        for dy in (-RACK_DEPTH / 2 + 0.05, RACK_DEPTH / 2 - 0.05):
            b.box(((x_up[0] + x_up[-1]) / 2, yc + dy, z), (x_up[-1] - x_up[0], 0.05, 0.12), beam)
    # stored loads: the floor level and each beam level, bays with 0-3 pallets
    for i in range(n_bays):
        for z in (0.0, *level_z):
            n = int(rng.integers(0, 4))
            for k in range(n):
                cx = x_up[i] + BAY * (k + 0.5) / 3
                lh = rng.uniform(0.3, 1.0)
                base = z + (0.06 if z > 0 else 0.0)
                b.box((cx, yc, base + 0.07), (0.8, 1.2, 0.14), "wood")
                b.box(
                    (cx, yc, base + 0.14 + lh / 2),
                    (0.76, 1.16, lh),
                    str(rng.choice(["cardboard", "foil", "plastic"])),
                )
    return b.build(-1, "hall/rack", clamp=False, normalise=False)


def make_hall(rng: np.random.Generator, size_x: float = 40.0, size_y: float = 30.0) -> list[Asset]:
    """A static hall in WORLD coordinates, centred at the origin, floor top at z = 0.

    Args:
        rng: source of the wall height, pillar grid, rack layout and stored loads.
        size_x: inner length along x, metres (>= 8).
        size_y: inner width along y, metres (>= 8).

    Returns:
        Assets of class -1 named ``hall/floor``, ``hall/wall`` (4), ``hall/rack`` (one per
        rack row) and ``hall/pillar`` (one per pillar).
    """
    if size_x < 8.0 or size_y < 8.0:
        raise SimulationError(f"hall size {size_x} x {size_y} m is too small; need >= 8 x 8 m")
    hx, hy = size_x / 2, size_y / 2
    out: list[Asset] = []

    floor = MeshBuilder(rng)
    floor.box((0, 0, -0.05), (size_x + 2 * WALL_T, size_y + 2 * WALL_T, 0.1), "concrete")
    out.append(floor.build(-1, "hall/floor", clamp=False, normalise=False))

    wall_h = rng.uniform(4.0, 6.0)
    for cx, cy, sx, sy in (
        (0.0, hy + WALL_T / 2, size_x + 2 * WALL_T, WALL_T),
        (0.0, -hy - WALL_T / 2, size_x + 2 * WALL_T, WALL_T),
        (hx + WALL_T / 2, 0.0, WALL_T, size_y),
        (-hx - WALL_T / 2, 0.0, WALL_T, size_y),
    ):
        w = MeshBuilder(rng)
        w.box((cx, cy, wall_h / 2), (sx, sy, wall_h), "painted_wall")
        out.append(w.build(-1, "hall/wall", clamp=False, normalise=False))

    # racks along both long walls, leaving a 3 m gap at each end for doors / aisles
    gap = 3.0
    for side in (1, -1):
        if rng.random() < 0.85:
            x0 = -hx + gap + rng.uniform(0.0, 2.0)
            x1 = hx - gap - rng.uniform(0.0, 2.0)
            out.append(_rack(rng, x0, x1, side * (hy - 0.1 - RACK_DEPTH), -side, wall_h - 0.4))
    # a free-standing double rack row in the middle of large halls
    if size_y >= 24.0 and rng.random() < 0.6:
        x0, x1 = -hx / 2, hx / 2
        yc = rng.uniform(-hy / 4, hy / 4)
        out.append(_rack(rng, x0, x1, yc + RACK_DEPTH, 1, wall_h - 0.4))
        out.append(_rack(rng, x0, x1, yc - RACK_DEPTH, -1, wall_h - 0.4))

    # pillars on a grid, kept clear of the racks along the walls
    pitch_x = rng.uniform(8.0, 12.0)
    n_x = max(int(size_x // pitch_x) - 1, 0)
    rows_y = [-hy / 2.0, hy / 2.0] if size_y >= 16.0 else [0.0]
    steel = rng.random() < 0.5
    for i in range(n_x):
        x = -hx + (i + 1) * size_x / (n_x + 1)
        for y in rows_y:
            p = MeshBuilder(rng)
            if steel:  # H-beam column
                p.box((x, y, wall_h / 2), (0.3, 0.02, wall_h), "painted_metal")
                for dx in (-0.14, 0.14):
                    p.box((x + dx, y, wall_h / 2), (0.02, 0.3, wall_h), "painted_metal")
                p.box((x, y, 0.6), (0.36, 0.36, 1.2), "plastic")  # yellow impact guard
            else:  # concrete column
                s = rng.uniform(0.4, 0.6)
                p.box((x, y, wall_h / 2), (s, s, wall_h), "concrete")
            out.append(p.build(-1, "hall/pillar", clamp=False, normalise=False))
    return out
