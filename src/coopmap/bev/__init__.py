"""Bird's-eye-view encoding of point clouds (DESIGN.md §2)."""

from coopmap.bev.encode import (
    encode,
    encode_batch_torch,
    ground_level,
    ground_relative_geometry,
    obstacle_mask,
)
from coopmap.bev.geometry import BEVGeometry

__all__ = [
    "BEVGeometry",
    "encode",
    "encode_batch_torch",
    "ground_level",
    "ground_relative_geometry",
    "obstacle_mask",
]
