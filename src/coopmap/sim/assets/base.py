"""Mesh building blocks of the procedural assets.

An asset is assembled from cached unit primitives (box, cylinder, sphere), each copied
through a 4 x 4 affine transform; the parts are concatenated once at the end into a
``trimesh.Trimesh``. Overlapping parts are fine for ray casting, so no boolean ops.

Object frame (REP-103): +x is the heading (length ``l``), +y left (width ``w``), z up.
:meth:`MeshBuilder.build` moves the mesh so that its axis-aligned bounding box is centred
at x = y = 0 with its bottom at z = 0, and reports ``dims = (w, l, h)`` = its extents
along (y, x, z).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import cache

import numpy as np
import trimesh

from coopmap.classes import CLASSES
from coopmap.errors import SimulationError

Vec3 = Sequence[float] | np.ndarray
"""A 3-vector in metres: a tuple or a (3,) array."""

__all__ = [
    "MATERIALS",
    "Asset",
    "MeshBuilder",
    "Vec3",
    "rot_x",
    "rot_y",
    "rot_z",
    "sample_dims",
]

# Typical LiDAR (905 nm) reflectivity ranges of industrial materials, as a fraction.
MATERIALS: dict[str, tuple[float, float]] = {
    "metal": (0.45, 0.70),  # brushed / galvanised steel, aluminium
    "painted_metal": (0.30, 0.60),  # powder-coated frames, robot covers
    "dark_metal": (0.10, 0.25),  # black anodised / cast parts
    "plastic": (0.25, 0.55),
    "dark_plastic": (0.05, 0.18),
    "rubber": (0.03, 0.10),  # tyres, bumpers
    "cloth": (0.10, 0.35),  # upholstery, clothes
    "cloth_dark": (0.04, 0.15),  # dark trousers, jackets
    "hi_vis": (0.60, 0.90),  # safety vests with retro-reflective stripes
    "skin": (0.35, 0.55),
    "hair": (0.05, 0.20),
    "wood": (0.35, 0.55),  # pallets, table tops
    "cardboard": (0.40, 0.60),
    "foil": (0.55, 0.80),  # stretch-wrapped loads
    "concrete": (0.20, 0.35),  # floors, pillars
    "painted_wall": (0.55, 0.85),
    "glass": (0.02, 0.08),
}


@dataclass
class Asset:
    """One procedural object, in its own frame.

    Attributes:
        class_id: 0..13 (DESIGN.md §2), or -1 for unlabelled clutter / static structure.
        name: "class/variant", e.g. ``"chair/office_armrests"``.
        mesh: triangle mesh, metres. Object frame: +x heading (length l), +y left (width w),
            z up; AABB centred at x = y = 0, bottom at z = 0. Hall parts are in the world
            frame instead (see :func:`coopmap.sim.assets.make_hall`).
        dims: (w, l, h) metres, the tight AABB extents along (y, x, z).
        reflectivity: (F,) float32 in [0, 1], one value per face of ``mesh``.
    """

    class_id: int
    name: str
    mesh: trimesh.Trimesh
    dims: tuple[float, float, float]
    reflectivity: np.ndarray


# --- transforms --------------------------------------------------------------------------


def rot_x(a: float) -> np.ndarray:
    """(3, 3) rotation about x by ``a`` radians."""
    c, s = np.cos(a), np.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_y(a: float) -> np.ndarray:
    """(3, 3) rotation about y by ``a`` radians (positive tips +z towards +x)."""
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rot_z(a: float) -> np.ndarray:
    """(3, 3) rotation about z by ``a`` radians (counter-clockwise seen from above)."""
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _align_z(direction: np.ndarray) -> np.ndarray:
    """(3, 3) rotation taking +z to the unit vector ``direction``."""
    d = direction / np.linalg.norm(direction)
    z = np.array([0.0, 0.0, 1.0])
    v = np.cross(z, d)
    c = float(np.dot(z, d))
    if np.linalg.norm(v) < 1e-9:
        return np.eye(3) if c > 0 else np.diag([1.0, -1.0, -1.0])
    k = np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])
    return np.eye(3) + k + k @ k * (1.0 / (1.0 + c))


# --- cached unit primitives ----------------------------------------------------------------


@cache
def _primitive(kind: str, sections: int = 16) -> tuple[np.ndarray, np.ndarray]:
    """(V, 3) float64 vertices and (F, 3) int64 faces of a unit primitive, read-only.

    ``box``: cube of side 1 centred at the origin. ``cylinder``: radius 1, height 1,
    axis z, centred. ``sphere``: radius 1 (icosphere, 80 faces; ``sections`` >= 24 gives
    320). ``cone``: base radius 1 at z = -0.5, apex at z = +0.5.
    """
    if kind == "box":
        m = trimesh.creation.box(extents=(1.0, 1.0, 1.0))
    elif kind == "cylinder":
        m = trimesh.creation.cylinder(radius=1.0, height=1.0, sections=sections)
    elif kind == "sphere":
        m = trimesh.creation.icosphere(subdivisions=2 if sections >= 24 else 1, radius=1.0)
    elif kind == "cone":
        m = trimesh.creation.cone(radius=1.0, height=1.0, sections=sections)
        m.apply_translation((0.0, 0.0, -0.5))
    else:
        raise SimulationError(f"unknown primitive {kind!r}")
    v = np.ascontiguousarray(m.vertices, dtype=np.float64)
    f = np.ascontiguousarray(m.faces, dtype=np.int64)
    v.setflags(write=False)
    f.setflags(write=False)
    return v, f


class MeshBuilder:
    """Collects transformed primitive copies with a material each, then builds an Asset.

    Every ``add_*`` method takes metres in the object frame and a material name of
    :data:`MATERIALS`; the face reflectivity is drawn once per material per builder (one
    object's parts of the same material look alike) from ``rng``.
    """

    def __init__(self, rng: np.random.Generator) -> None:
        self.rng = rng
        self._verts: list[np.ndarray] = []
        self._faces: list[np.ndarray] = []
        self._refl: list[np.ndarray] = []
        self._material_value: dict[str, float] = {}
        self._nv = 0

    def reflectivity(self, material: str) -> float:
        """The reflectivity of ``material`` for this object, drawn on first use."""
        if material not in self._material_value:
            try:
                lo, hi = MATERIALS[material]
            except KeyError:
                raise SimulationError(
                    f"unknown material {material!r}; expected one of {', '.join(MATERIALS)}"
                ) from None
            self._material_value[material] = float(self.rng.uniform(lo, hi))
        return self._material_value[material]

    def add_raw(self, vertices: np.ndarray, faces: np.ndarray, material: str) -> None:
        """Append a (V, 3) vertex / (F, 3) face mesh part as it is."""
        self._verts.append(np.asarray(vertices, dtype=np.float64))
        self._faces.append(np.asarray(faces, dtype=np.int64) + self._nv)
        self._refl.append(np.full(len(faces), self.reflectivity(material), dtype=np.float32))
        self._nv += len(vertices)

    def add(
        self,
        kind: str,
        scale: Vec3,
        material: str,
        center: Vec3 = (0.0, 0.0, 0.0),
        rotation: np.ndarray | None = None,
        sections: int = 16,
        taper: float = 1.0,
    ) -> None:
        """Append a unit primitive scaled by ``scale`` (x, y, z), rotated, then moved.

        ``taper`` scales the primitive's top (z = +0.5) cross-section relative to its
        bottom, making frusta from cylinders and boxes.
        """
        v, f = _primitive(kind, sections)
        v = v * np.asarray(scale, dtype=np.float64)
        if taper != 1.0:
            t = 1.0 + (taper - 1.0) * (v[:, 2:3] / float(scale[2]) + 0.5)
            v = np.concatenate([v[:, :2] * t, v[:, 2:]], axis=1)
        if rotation is not None:
            v = v @ np.asarray(rotation).T
        self.add_raw(v + np.asarray(center, dtype=np.float64), f, material)

    def box(
        self,
        center: Vec3,
        size: Vec3,
        material: str,
        rotation: np.ndarray | None = None,
        taper: float = 1.0,
    ) -> None:
        """Axis-aligned (then rotated) box of ``size`` (x, y, z) metres at ``center``."""
        self.add("box", size, material, center, rotation, taper=taper)

    def cylinder(
        self,
        center: Vec3,
        radius: float,
        height: float,
        material: str,
        sections: int = 16,
        rotation: np.ndarray | None = None,
        taper: float = 1.0,
        radius_y: float | None = None,
    ) -> None:
        """Cylinder with axis z (then rotated), ``radius`` (x; ``radius_y`` along y)."""
        ry = radius if radius_y is None else radius_y
        self.add("cylinder", (radius, ry, height), material, center, rotation, sections, taper)

    def rod(
        self,
        p0: Vec3,
        p1: Vec3,
        radius: float,
        material: str,
        sections: int = 8,
        radius_y: float | None = None,
    ) -> None:
        """Cylinder of ``radius`` from point ``p0`` to point ``p1`` (metres)."""
        a = np.asarray(p0, dtype=np.float64)
        b = np.asarray(p1, dtype=np.float64)
        length = float(np.linalg.norm(b - a))
        if length < 1e-9:
            return
        ry = radius if radius_y is None else radius_y
        self.add("cylinder", (radius, ry, length), material, (a + b) / 2, _align_z(b - a), sections)

    def wheel(self, center: Vec3, radius: float, width: float, material: str = "rubber") -> None:
        """Wheel with its axle along y (rolls along x)."""
        self.cylinder(center, radius, width, material, sections=16, rotation=rot_x(np.pi / 2))

    def sphere(
        self,
        center: Vec3,
        radius: float | Vec3,
        material: str,
        fine: bool = False,
    ) -> None:
        """Sphere (or ellipsoid for a 3-vector ``radius``) at ``center``."""
        r = (radius, radius, radius) if isinstance(radius, int | float) else radius
        self.add("sphere", r, material, center, sections=24 if fine else 16)

    @property
    def num_faces(self) -> int:
        """Faces collected so far."""
        return int(sum(len(f) for f in self._faces))

    def build(
        self,
        class_id: int,
        name: str,
        clamp: bool = True,
        normalise: bool = True,
    ) -> Asset:
        """Concatenate the parts into an Asset.

        With ``normalise`` the mesh is moved so its AABB is centred at x = y = 0 with its
        bottom at z = 0. With ``clamp`` (labelled classes only) an extent that falls
        outside the catalogue's ``dims_min..dims_max`` is scaled back into it about the
        centre (a safety net: the part layouts are designed to stay inside).
        """
        if not self._verts:
            raise SimulationError(f"asset {name!r} has no parts")
        v = np.concatenate(self._verts)
        f = np.concatenate(self._faces)
        refl = np.concatenate(self._refl)
        if normalise:
            lo, hi = v.min(axis=0), v.max(axis=0)
            v = v - np.array([(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, lo[2]])
            if clamp and class_id >= 0:
                info = CLASSES[class_id]
                ext = hi - lo  # (x, y, z) = (l, w, h)
                lo_b = np.array([info.dims_min[1], info.dims_min[0], info.dims_min[2]])
                hi_b = np.array([info.dims_max[1], info.dims_max[0], info.dims_max[2]])
                target = np.clip(ext, lo_b + 1e-6, hi_b - 1e-6)
                v = v * (target / np.maximum(ext, 1e-9))
        mesh = trimesh.Trimesh(vertices=v, faces=f, process=False, validate=False)
        ext = v.max(axis=0) - v.min(axis=0)
        dims = (float(ext[1]), float(ext[0]), float(ext[2]))
        return Asset(class_id=class_id, name=name, mesh=mesh, dims=dims, reflectivity=refl)


def sample_dims(class_id: int, rng: np.random.Generator, spread: float = 1.0) -> np.ndarray:
    """(3,) float64 (w, l, h) drawn uniformly inside the class's catalogue range.

    ``spread`` < 1 narrows the range about the nominal dims.
    """
    info = CLASSES[class_id]
    nom = np.asarray(info.dims)
    lo = nom + spread * (np.asarray(info.dims_min) - nom)
    hi = nom + spread * (np.asarray(info.dims_max) - nom)
    return rng.uniform(lo, hi)
