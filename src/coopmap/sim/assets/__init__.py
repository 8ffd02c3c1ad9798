"""Procedural triangle-mesh assets of the LiDAR simulator (issue 3, "Assets").

One generator per class of DESIGN.md §2 at real-world dimensions, each with at least two
variants and per-instance variation (sizes inside the catalogue's ``dims_min..dims_max``,
varying parts and poses), plus unlabelled clutter and a static hall.

Object frame (REP-103): +x = heading (length l), +y = left (width w), z up; every object
asset's axis-aligned bounding box is centred at x = y = 0 and stands on z = 0, and
``Asset.dims`` = (w, l, h) are its tight extents along (y, x, z). Hall assets are in the
world frame. Per-face reflectivity comes from the material of each part.

Example:
    >>> rng = np.random.default_rng(0)
    >>> chair = make_asset(2, rng, "office_armrests")
    >>> walker = make_person(rng, shape=3, phase=0.25)
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from coopmap.classes import NUM_CLASSES
from coopmap.errors import SimulationError
from coopmap.sim.assets.base import MATERIALS, Asset, MeshBuilder
from coopmap.sim.assets.hall import make_hall
from coopmap.sim.assets.objects import OBJECT_VARIANTS, make_clutter
from coopmap.sim.assets.people import BODY_SHAPES, POSES, BodyShape, make_person
from coopmap.sim.assets.robots import ROBOT_VARIANTS

__all__ = [
    "BODY_SHAPES",
    "MATERIALS",
    "POSES",
    "REGISTRY",
    "Asset",
    "BodyShape",
    "MeshBuilder",
    "make_asset",
    "make_clutter",
    "make_hall",
    "make_person",
    "variants",
]


def _person(rng: np.random.Generator, variant: str, phase: float | None = None) -> Asset:
    return make_person(rng, phase=phase, pose=variant)


REGISTRY: dict[int, tuple[tuple[str, ...], Callable[[np.random.Generator, str], Asset]]] = {
    0: (POSES, _person),
    **OBJECT_VARIANTS,
    **ROBOT_VARIANTS,
}
"""Class id -> (variant names, builder(rng, variant)); a plain dict, patchable in tests."""

# Probability of each pose when a person's variant is not given and no phase is asked for.
_POSE_WEIGHTS = np.array([0.6, 0.25, 0.15])


def variants(class_id: int) -> tuple[str, ...]:
    """The variant names of ``class_id`` (0..13), at least two each."""
    if not 0 <= int(class_id) < NUM_CLASSES:
        raise SimulationError(f"class id {class_id!r} is not in 0..{NUM_CLASSES - 1}")
    return REGISTRY[int(class_id)][0]


def make_asset(
    class_id: int,
    rng: np.random.Generator,
    variant: str | None = None,
    phase: float | None = None,
) -> Asset:
    """Build one random instance of ``class_id``.

    Args:
        class_id: 0..13.
        rng: source of every random choice; the same generator state gives the same mesh.
        variant: one of :func:`variants` (None = uniform random choice; for people a
            walking, standing or carrying pose with probabilities 0.6 / 0.25 / 0.15, or
            walking when ``phase`` is given).
        phase: walking-cycle phase in [0, 1) for people (ignored by other classes).

    Returns:
        Asset with dims inside ``CLASSES[class_id].dims_min..dims_max``.
    """
    names = variants(class_id)
    if variant is None:
        if class_id == 0:
            variant = "walk" if phase is not None else str(rng.choice(names, p=_POSE_WEIGHTS))
        else:
            variant = str(names[int(rng.integers(len(names)))])
    elif variant not in names:
        raise SimulationError(
            f"unknown variant {variant!r} of class {class_id}; expected one of {', '.join(names)}"
        )
    if class_id == 0:
        return _person(rng, variant, phase)
    return REGISTRY[class_id][1](rng, variant)
