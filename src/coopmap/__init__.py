"""coopmap: multi-robot LiDAR perception for industrial halls.

Pipeline: point cloud -> BEV image (:mod:`coopmap.bev`) -> multi-task CNN
(:mod:`coopmap.model`) -> per-robot boxes + segmentation -> central map builder
(:mod:`coopmap.mapping`) -> instance table + semantic occupancy map.
"""

__version__ = "0.1.0"
__all__ = ["__version__"]
