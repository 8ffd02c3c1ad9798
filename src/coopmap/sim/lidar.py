"""Rotating-LiDAR sensor model and Embree ray casting (open3d ``RaycastingScene``).

A :class:`LidarProfile` describes a spinning multi-beam sensor: ``channels`` rings at
fixed elevations, ``azimuth_steps`` firings per turn, a range window and a noise model.
:class:`RayCaster` holds the triangle meshes of one scene, each tagged with an instance
id and a per-face reflectivity, and :meth:`RayCaster.scan` fires every ring x azimuth
ray of a profile from a sensor pose:

1. rotate the profile's unit ray directions (computed once per profile) into the world;
2. cast them with Embree; drop misses and hits outside [min_range, max_range];
3. add Gaussian range noise N(mean, std) along each ray and drop beams with the
   dropout probability;
4. intensity = reflectivity of the hit face x |cos(incidence)|, in [0, 1] (real sensors
   calibrate away the 1/r^2 fall-off, so none is modelled);
5. return the points in the sensor frame with each point's instance id.
"""

from __future__ import annotations

from functools import cache, lru_cache
from pathlib import Path

import numpy as np
from pydantic import Field, model_validator

from coopmap.config import StrictModel, load_config, preset_path
from coopmap.errors import SimulationError

__all__ = [
    "LIDAR_PRESETS",
    "LidarProfile",
    "RayCaster",
    "ScanEffects",
    "lidar_profile",
    "ray_directions",
]

STATIC_ID = -1
"""Instance id of points on static structure and unlabelled clutter."""


class ScanEffects(StrictModel):
    """Sensor effects of real LiDARs beyond range noise (all off by default).

    * ``edge_mix``: probability that a return at a depth edge (its azimuth neighbour in
      the ring more than ``edge_jump`` m away) is a mixed pixel, its range drawn between
      the two surfaces;
    * ``dark_dropout``: miss probability of the darkest returns, falling linearly to 0
      at intensity ``dark_level`` (dark paint, black clothes, rubber);
    * ``intensity_gain``: a per-scan calibration factor drawn from this range;
    * ``intensity_off_p``: probability that the scan has no intensity at all (all 0, as
      drivers that do not report it).
    """

    edge_mix: float = Field(default=0.0, ge=0.0, le=1.0)
    edge_jump: float = Field(default=0.3, gt=0.0)
    dark_dropout: float = Field(default=0.0, ge=0.0, le=1.0)
    dark_level: float = Field(default=0.12, gt=0.0)
    intensity_gain: tuple[float, float] = (1.0, 1.0)
    intensity_off_p: float = Field(default=0.0, ge=0.0, le=1.0)

    @property
    def active(self) -> bool:
        return (
            self.edge_mix > 0
            or self.dark_dropout > 0
            or self.intensity_gain != (1.0, 1.0)
            or self.intensity_off_p > 0
        )


class LidarProfile(StrictModel):
    """A rotating multi-beam LiDAR (angles in degrees, ranges in metres).

    The ring elevations are ``vertical_angles`` when given, else ``channels`` angles
    evenly spaced from ``vertical_min`` to ``vertical_max`` (both included).
    """

    name: str
    channels: int = Field(gt=0)
    vertical_angles: tuple[float, ...] | None = None
    vertical_min: float = -16.0
    vertical_max: float = 15.0
    azimuth_steps: int = Field(gt=0)
    min_range: float = Field(default=0.01, ge=0.0)
    max_range: float = Field(default=30.0, gt=0.0)
    range_noise_mean: float = 0.005
    range_noise_std: float = Field(default=0.01, ge=0.0)
    dropout: float = Field(default=0.0, ge=0.0, lt=1.0)
    rate_hz: float = Field(default=10.0, gt=0.0)

    model_config = {**StrictModel.model_config, "frozen": True}

    @model_validator(mode="after")
    def _check(self) -> LidarProfile:
        if self.vertical_angles is not None and len(self.vertical_angles) != self.channels:
            raise ValueError(
                f"vertical_angles has {len(self.vertical_angles)} entries, channels is {self.channels}"
            )
        if self.max_range <= self.min_range:
            raise ValueError(
                f"max_range ({self.max_range}) must exceed min_range ({self.min_range})"
            )
        if not self.vertical_max > self.vertical_min and self.vertical_angles is None:
            raise ValueError(
                f"vertical_max ({self.vertical_max}) must exceed vertical_min ({self.vertical_min})"
            )
        return self

    @property
    def num_rays(self) -> int:
        """Rays per full turn (channels x azimuth_steps)."""
        return self.channels * self.azimuth_steps

    def elevations(self) -> np.ndarray:
        """(channels,) float64 ring elevations, radians, lowest first."""
        if self.vertical_angles is not None:
            deg = np.sort(np.asarray(self.vertical_angles, dtype=np.float64))
        else:
            deg = np.linspace(self.vertical_min, self.vertical_max, self.channels)
        return np.deg2rad(deg)

    def azimuths(self) -> np.ndarray:
        """(azimuth_steps,) float64 firing azimuths, radians in [0, 2 pi)."""
        return np.arange(self.azimuth_steps) * (2 * np.pi / self.azimuth_steps)


@lru_cache(maxsize=8)
def ray_directions(profile: LidarProfile) -> np.ndarray:
    """(channels * azimuth_steps, 3) float32 unit ray directions in the sensor frame.

    Ordered ring-major (all azimuths of the lowest ring first); computed once per profile.
    """
    el, az = np.meshgrid(profile.elevations(), profile.azimuths(), indexing="ij")
    d = np.stack([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)], axis=-1)
    d = d.reshape(-1, 3).astype(np.float32)
    d.setflags(write=False)
    return d


@lru_cache(maxsize=8)
def _ray_template(profile: LidarProfile) -> np.ndarray:
    """(R, 6) float32 rays ``[0, 0, 0, dx, dy, dz]`` of ``profile`` in the sensor frame."""
    rays = np.zeros((profile.num_rays, 6), np.float32)
    rays[:, 3:] = ray_directions(profile)
    rays.setflags(write=False)
    return rays


# name -> preset file stem under configs/lidar/
LIDAR_PRESETS: dict[str, str] = {
    "xt32": "xt32",
    "vlp16": "vlp16",
    "os1_64": "os1_64",
    "os1_64_2048": "os1_64_2048",
}


@cache
def _preset(stem: str) -> LidarProfile:
    return load_config(LidarProfile, preset_path(stem, "lidar"))


def lidar_profile(name_or_path: str | Path = "xt32") -> LidarProfile:
    """Load a sensor profile by preset name (a key of :data:`LIDAR_PRESETS`) or YAML path."""
    key = str(name_or_path).lower()
    if key in LIDAR_PRESETS:
        return _preset(LIDAR_PRESETS[key])
    path = Path(name_or_path)
    if path.suffix in (".yaml", ".yml"):
        return load_config(LidarProfile, path)
    raise SimulationError(
        f"unknown LiDAR profile {name_or_path!r}; expected one of {sorted(LIDAR_PRESETS)} or a YAML file"
    )


class RayCaster:
    """Triangle meshes of one scene in an Embree BVH, each tagged with an instance id.

    Add meshes with :meth:`add_mesh` (vertices in the world frame), then call
    :meth:`scan` or :meth:`cast`. Instance id -1 marks static structure and clutter.
    ``nthreads`` is the number of casting threads (0 = all cores; 1 in pool workers).
    """

    def __init__(self, nthreads: int = 0) -> None:
        import open3d as o3d

        self._o3d = o3d
        self.nthreads = int(nthreads)
        self._scene = o3d.t.geometry.RaycastingScene()
        self._instance: list[int] = []
        self._refl: list[np.ndarray] = []
        self._lookup: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None

    def __len__(self) -> int:
        return len(self._instance)

    def add_mesh(
        self,
        vertices: np.ndarray,
        faces: np.ndarray,
        instance_id: int = STATIC_ID,
        reflectivity: np.ndarray | float = 0.5,
    ) -> int:
        """Add a mesh; return its geometry id.

        Args:
            vertices: (V, 3) world-frame vertices, m.
            faces: (F, 3) vertex indices.
            instance_id: id reported for points on this mesh (-1 static / clutter).
            reflectivity: (F,) per-face or scalar reflectivity in [0, 1].
        """
        v = np.ascontiguousarray(vertices, dtype=np.float32)
        f = np.ascontiguousarray(faces, dtype=np.uint32)
        if v.ndim != 2 or v.shape[1] != 3 or f.ndim != 2 or f.shape[1] != 3 or len(f) == 0:
            raise SimulationError(
                f"mesh needs (V, 3) vertices and (F>0, 3) faces, got {v.shape}, {f.shape}"
            )
        refl = np.broadcast_to(np.asarray(reflectivity, dtype=np.float32), (len(f),))
        gid = int(
            self._scene.add_triangles(
                self._o3d.core.Tensor.from_numpy(v), self._o3d.core.Tensor.from_numpy(f)
            )
        )
        if gid != len(self._instance):
            raise SimulationError(
                f"open3d returned geometry id {gid}, expected {len(self._instance)}"
            )
        self._instance.append(int(instance_id))
        self._refl.append(np.clip(refl, 0.0, 1.0))
        self._lookup = None
        return gid

    def _tables(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        if self._lookup is None:
            counts = np.array([len(r) for r in self._refl], dtype=np.int64)
            offsets = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.int64)
            refl = np.concatenate(self._refl) if self._refl else np.zeros(0, np.float32)
            self._lookup = (np.asarray(self._instance, dtype=np.int32), offsets, refl)
        return self._lookup

    def cast(self, rays: np.ndarray) -> dict[str, np.ndarray]:
        """Cast (R, 6) float32 rays ``[ox, oy, oz, dx, dy, dz]`` (world frame, unit d).

        Returns numpy arrays: ``t_hit`` (R,) float32 (inf on a miss), ``geometry_ids``
        (R,) uint32, ``primitive_ids`` (R,) uint32, ``primitive_normals`` (R, 3) float32.
        """
        if not self._instance:
            raise SimulationError("RayCaster has no meshes; add some before casting")
        out = self._scene.cast_rays(
            self._o3d.core.Tensor.from_numpy(np.ascontiguousarray(rays, np.float32)),
            nthreads=self.nthreads,
        )
        return {
            k: out[k].numpy()
            for k in ("t_hit", "geometry_ids", "primitive_ids", "primitive_normals")
        }

    def scan(
        self,
        sensor_pose: np.ndarray,
        profile: LidarProfile,
        rng: np.random.Generator | None = None,
        effects: ScanEffects | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """One full turn of ``profile`` from ``sensor_pose``.

        Args:
            sensor_pose: (4, 4) homogeneous transform world <- sensor.
            profile: the sensor model.
            rng: draws range noise and dropout; ``None`` gives a noise-free scan.
            effects: mixed edge pixels, dark-surface misses, intensity calibration
                (needs ``rng``; None = none).

        Returns:
            points: (N, 4) float32 ``[x, y, z, intensity]`` in the sensor frame, m;
                ring-major firing order, misses removed.
            instance_ids: (N,) int32 instance id of the mesh each point hit (-1 static).
        """
        pose = np.asarray(sensor_pose, dtype=np.float64)
        if pose.shape != (4, 4):
            raise SimulationError(f"sensor_pose must be a (4, 4) matrix, got shape {pose.shape}")
        d_sensor = ray_directions(profile)
        rays = _ray_template(profile).copy()  # [R, 6], directions already in place
        rot = pose[:3, :3]
        if not np.allclose(rot, np.eye(3)):
            # element-wise, not a BLAS matmul: multi-threaded OpenBLAS fights Embree's threads
            r32 = rot.astype(np.float32)
            for k in range(3):
                rays[:, 3 + k] = (
                    r32[k, 0] * d_sensor[:, 0]
                    + r32[k, 1] * d_sensor[:, 1]
                    + r32[k, 2] * d_sensor[:, 2]
                )
        rays[:, :3] = pose[:3, 3]
        hit = self.cast(rays)

        r = hit["t_hit"]
        fx = effects if (effects is not None and effects.active and rng is not None) else None
        if fx is not None and fx.edge_mix > 0:
            r = _mix_edges(r, profile, fx, rng)  # type: ignore[arg-type]
        keep = np.isfinite(r)
        if rng is not None:
            noise = rng.standard_normal(len(r), dtype=np.float32)
            r = r + (
                noise * np.float32(profile.range_noise_std) + np.float32(profile.range_noise_mean)
            )
            if profile.dropout > 0:
                keep &= rng.random(len(r)) >= profile.dropout
        keep &= (r >= profile.min_range) & (r <= profile.max_range)
        idx = np.flatnonzero(keep)

        gid = hit["geometry_ids"][idx].astype(np.int64)
        inst_table, offsets, refl_table = self._tables()
        refl = refl_table[offsets[gid] + hit["primitive_ids"][idx].astype(np.int64)]
        cos_inc = np.abs(np.einsum("ij,ij->i", hit["primitive_normals"][idx], rays[idx, 3:]))

        points = np.empty((len(idx), 4), np.float32)
        points[:, :3] = d_sensor[idx] * r[idx, None]
        points[:, 3] = np.clip(refl * cos_inc, 0.0, 1.0)
        ids = inst_table[gid]
        if fx is not None:
            assert rng is not None
            if fx.dark_dropout > 0:
                p_miss = fx.dark_dropout * np.clip(1.0 - points[:, 3] / fx.dark_level, 0.0, 1.0)
                seen = rng.random(len(points)) >= p_miss
                points, ids = points[seen], ids[seen]
            gain = rng.uniform(*fx.intensity_gain)
            points[:, 3] = np.clip(points[:, 3] * np.float32(gain), 0.0, 1.0)
            if rng.random() < fx.intensity_off_p:
                points[:, 3] = 0.0
        return points, ids


def _mix_edges(
    r: np.ndarray, profile: LidarProfile, fx: ScanEffects, rng: np.random.Generator
) -> np.ndarray:
    """(R,) ranges with mixed pixels at depth edges (ring-major ray order)."""
    r2 = np.array(r, dtype=np.float32).reshape(profile.channels, profile.azimuth_steps)
    nxt = np.roll(r2, -1, axis=1)
    with np.errstate(invalid="ignore"):  # inf - inf at two misses: not an edge
        edge = np.isfinite(r2) & np.isfinite(nxt) & (np.abs(nxt - r2) > fx.edge_jump)
    edge &= rng.random(r2.shape) < fx.edge_mix
    u = rng.uniform(0.15, 0.85, size=int(edge.sum())).astype(np.float32)
    r2[edge] = r2[edge] + u * (nxt[edge] - r2[edge])
    return r2.reshape(-1)
