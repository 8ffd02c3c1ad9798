"""Bird's-eye-view encoding of point clouds (DESIGN.md §2)."""

from coopmap.bev.geometry import BEVGeometry

__all__ = ["BEVGeometry"]
