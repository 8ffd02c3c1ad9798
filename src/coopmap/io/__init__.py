"""Point-cloud input and output: files (KITTI .bin, .npy, PCD) and sensor_msgs/PointCloud2.

Everything ends in the same array: (N, 4) float32 ``[x, y, z, intensity]``, sensor frame,
metres. The PointCloud2 functions import no ROS package until a message is built.
"""

from coopmap.io.pointcloud import read_pcd, read_points, write_pcd, write_points
from coopmap.io.pointcloud2 import (
    array_to_pointcloud2,
    pointcloud2_to_array,
    pointcloud2_to_structured,
)

__all__ = [
    "array_to_pointcloud2",
    "pointcloud2_to_array",
    "pointcloud2_to_structured",
    "read_pcd",
    "read_points",
    "write_pcd",
    "write_points",
]
