"""Point-cloud input and output: files (PCD, KITTI .bin, nuScenes .pcd.bin, PLY, .npy) and
sensor_msgs/PointCloud2 of the common drivers.

Everything ends in the same array: (N, 4) float32 ``[x, y, z, intensity]``, sensor frame,
metres, intensity on the [0, 1] scale (:mod:`coopmap.io.intensity` documents each
source's scale and the ``intensity`` option). The PointCloud2 functions import no ROS
package until a message is built.
"""

from coopmap.io.intensity import INTENSITY_SCALES, normalize_intensity
from coopmap.io.pointcloud import (
    MAX_POINTS,
    POINT_SUFFIXES,
    read_pcd,
    read_points,
    write_pcd,
    write_points,
)
from coopmap.io.pointcloud2 import (
    array_to_pointcloud2,
    pointcloud2_to_array,
    pointcloud2_to_points,
    pointcloud2_to_structured,
)

__all__ = [
    "INTENSITY_SCALES",
    "MAX_POINTS",
    "POINT_SUFFIXES",
    "array_to_pointcloud2",
    "normalize_intensity",
    "pointcloud2_to_array",
    "pointcloud2_to_points",
    "pointcloud2_to_structured",
    "read_pcd",
    "read_points",
    "write_pcd",
    "write_points",
]
