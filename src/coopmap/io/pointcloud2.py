"""sensor_msgs/PointCloud2 <-> NumPy, without copying the payload where the layout allows.

The functions are duck-typed: a message is anything with ``height``, ``width``,
``fields`` (each with ``name``, ``offset``, ``datatype``, ``count``), ``is_bigendian``,
``point_step``, ``row_step`` and ``data`` (bytes, ``array.array('B')`` as rclpy gives it,
or a uint8 NumPy array as rosbags gives it). So rclpy messages and rosbags message
objects both work, and no ROS package is imported until :func:`array_to_pointcloud2`
builds a message.

The payload is viewed, not copied, as a structured array whose fields sit at the message's
offsets with ``itemsize = point_step`` and rows ``row_step`` bytes apart; any field order,
padding inside a point or at the end of a row, organised clouds (height > 1) and
big-endian data are handled by that view's dtype and strides.
"""

from __future__ import annotations

import array
import sys
from typing import Any, Literal

import numpy as np

from coopmap.errors import PointCloudError
from coopmap.io.intensity import normalize_intensity

__all__ = [
    "POINTFIELD_DATATYPES",
    "array_to_pointcloud2",
    "pointcloud2_dtype",
    "pointcloud2_to_array",
    "pointcloud2_to_points",
    "pointcloud2_to_structured",
]

# sensor_msgs/PointField datatype constant -> NumPy kind (byte order added per message)
POINTFIELD_DATATYPES: dict[int, str] = {
    1: "i1",  # INT8
    2: "u1",  # UINT8
    3: "i2",  # INT16
    4: "u2",  # UINT16
    5: "i4",  # INT32
    6: "u4",  # UINT32
    7: "f4",  # FLOAT32
    8: "f8",  # FLOAT64
}
_NUMPY_TO_DATATYPE = {kind: code for code, kind in POINTFIELD_DATATYPES.items()}
_XYZ = ("x", "y", "z")


def pointcloud2_dtype(msg: Any) -> np.dtype:
    """Structured dtype of one point of ``msg``: the message's fields at their offsets.

    ``itemsize`` is ``point_step``; the byte order is the message's (``is_bigendian``).
    Fields with ``count > 1`` become sub-arrays.
    """
    order = ">" if msg.is_bigendian else "<"
    names: list[str] = []
    formats: list[Any] = []
    offsets: list[int] = []
    for f in msg.fields:
        kind = POINTFIELD_DATATYPES.get(int(f.datatype))
        if kind is None:
            raise PointCloudError(f"PointCloud2 field {f.name!r} has unknown datatype {f.datatype}")
        if f.name in names:
            raise PointCloudError(f"PointCloud2 field {f.name!r} appears twice")
        count = max(1, int(f.count))
        end = int(f.offset) + np.dtype(kind).itemsize * count
        if int(f.offset) < 0 or end > int(msg.point_step):
            raise PointCloudError(
                f"PointCloud2 field {f.name!r} (offset {f.offset}, {count} x {kind}) does not fit "
                f"point_step {msg.point_step}"
            )
        names.append(f.name)
        formats.append(order + kind if count == 1 else (order + kind, (count,)))
        offsets.append(int(f.offset))
    try:
        return np.dtype(
            {
                "names": names,
                "formats": formats,
                "offsets": offsets,
                "itemsize": int(msg.point_step),
            }
        )
    except ValueError as err:
        raise PointCloudError(
            f"PointCloud2 fields {list(zip(names, offsets, strict=True))} do not fit point_step "
            f"{msg.point_step}: {err}"
        ) from None


def _payload(msg: Any) -> np.ndarray:
    data = msg.data
    if isinstance(data, np.ndarray):
        return data.reshape(-1).view(np.uint8)
    try:
        return np.frombuffer(data, dtype=np.uint8)
    except TypeError:  # a list of ints
        return np.asarray(data, dtype=np.uint8)


def pointcloud2_to_structured(msg: Any) -> np.ndarray:
    """View ``msg``'s payload as a (height, width) structured array (no copy).

    The view shares memory with ``msg.data``; copy it before changing it.

    Raises:
        PointCloudError: the fields do not fit ``point_step``, ``row_step`` is shorter than
            a row, or ``data`` is shorter than ``height`` rows.
    """
    dtype = pointcloud2_dtype(msg)
    height, width = int(msg.height), int(msg.width)
    point_step, row_step = int(msg.point_step), int(msg.row_step)
    if height and width and row_step < width * point_step:
        raise PointCloudError(
            f"PointCloud2 row_step {row_step} is shorter than width {width} x point_step {point_step}"
        )
    buf = _payload(msg)
    need = (height - 1) * row_step + width * point_step if height and width else 0
    if buf.size < need:
        raise PointCloudError(
            f"PointCloud2 data hold {buf.size} bytes, {height} rows of {width} points "
            f"(point_step {point_step}, row_step {row_step}) need {need}"
        )
    if need == 0:
        return np.zeros((height, width), dtype=dtype)
    return np.ndarray(
        shape=(height, width), dtype=dtype, buffer=buf, offset=0, strides=(row_step, point_step)
    )


def _fast_view(msg: Any, fields: tuple[str, ...]) -> np.ndarray | None:
    """(N, k) float32 view of the payload when the k fields are packed native float32 at 0, 4, ..."""
    if bool(msg.is_bigendian) != (sys.byteorder == "big"):
        return None
    by_name = {f.name: f for f in msg.fields}
    for i, name in enumerate(fields):
        f = by_name.get(name)
        if f is None or int(f.datatype) != 7 or int(f.offset) != 4 * i or max(1, int(f.count)) != 1:
            return None
    point_step, width, height = int(msg.point_step), int(msg.width), int(msg.height)
    if point_step % 4 or point_step < 4 * len(fields) or int(msg.row_step) != width * point_step:
        return None
    n = width * height
    buf = _payload(msg)
    if buf.size < n * point_step or buf.ctypes.data % 4:
        return None
    floats = np.frombuffer(buf, dtype=np.float32, count=n * point_step // 4)
    return floats.reshape(n, point_step // 4)[:, : len(fields)]


def pointcloud2_to_array(
    msg: Any, fields: tuple[str, ...] | list[str] = ("x", "y", "z", "intensity")
) -> np.ndarray:
    """PointCloud2 -> (N, len(fields)) float32, N = height * width, row-major.

    x, y and z must exist; any other requested field the message lacks (e.g. intensity)
    is 0. NaN rows are kept. When the requested fields are native-endian float32 packed
    at offsets 0, 4, 8, ... the result is a view on ``msg.data`` (no copy; copy it before
    changing it), otherwise one copy of the requested fields.
    """
    fields = tuple(fields)
    names = {f.name for f in msg.fields}
    missing = [c for c in _XYZ if c in fields and c not in names]
    if missing:
        raise PointCloudError(
            f"PointCloud2 has no {'/'.join(missing)} field (fields: {', '.join(sorted(names))})"
        )
    fast = _fast_view(msg, fields)
    if fast is not None:
        return fast
    cloud = pointcloud2_to_structured(msg)
    out = np.zeros((cloud.size, len(fields)), dtype=np.float32)
    for i, name in enumerate(fields):
        if name in names:
            out[:, i] = cloud[name].reshape(cloud.size, -1)[:, 0]
    return out


def pointcloud2_to_points(
    msg: Any, intensity: str = "auto", intensity_name: str | None = None
) -> np.ndarray:
    """PointCloud2 of any driver -> (N, 4) float32 ``[x, y, z, intensity]``, N = height * width.

    The layouts of the common drivers all work (any field order, padding, organised or
    not, NaN rows of organised clouds kept): Velodyne (x y z intensity float32, ring u16,
    time f32), Ouster (x y z f32, intensity f32 signal, t u32, reflectivity u16, ring,
    ambient u16, range u32; padded to 48 bytes, organised), Hesai (nebula: intensity u8,
    return_type u8, channel u16, azimuth, elevation, distance f32, time_stamp u32;
    HesaiLidar_ROS_2: intensity f32, ring u16, timestamp f64) and Livox (x y z intensity
    f32, tag u8, line u8, timestamp f64; 26 bytes).

    The intensity is the field ``intensity_name`` or the first of
    :data:`~coopmap.io.intensity.INTENSITY_FIELDS` present (Ouster: ``reflectivity``),
    scaled by ``intensity`` (:func:`~coopmap.io.intensity.normalize_intensity`: the field's
    type and range decide for "auto"); 0 where the message has none.

    Raises:
        PointCloudError: no x/y/z field, no field ``intensity_name``, or a layout that does
            not fit the data.
    """
    from coopmap.io.pointcloud import intensity_field

    names = [f.name for f in msg.fields]
    inten = intensity_field(names, intensity_name)
    if intensity_name is not None and inten is None:
        raise PointCloudError(
            f"PointCloud2 has no intensity field {intensity_name!r} (fields: {', '.join(names)})"
        )
    xyz = pointcloud2_to_array(msg, _XYZ)
    out = np.zeros((len(xyz), 4), dtype=np.float32)
    out[:, :3] = xyz
    if inten is not None and len(out):
        values = pointcloud2_to_structured(msg)[inten].reshape(len(out), -1)[:, 0]
        out[:, 3] = normalize_intensity(values, intensity)
    return out


# ------------------------------------------------------------------------------------------
# building messages
# ------------------------------------------------------------------------------------------
def _as_structured(points: np.ndarray) -> np.ndarray:
    """(N, 3|4) / (H, W, 3|4) numbers -> structured float32 x, y, z[, intensity]; keeps 2-D shape."""
    arr = np.asarray(points)
    if arr.dtype.names:
        return arr if arr.ndim == 2 else arr.reshape(1, -1)
    if arr.ndim not in (2, 3) or arr.shape[-1] not in (3, 4) or arr.dtype.kind not in "iuf":
        raise PointCloudError(
            f"points must be (N, 3|4), (H, W, 3|4) numbers or a structured array, got {arr.dtype} {arr.shape}"
        )
    names = ("x", "y", "z", "intensity")[: arr.shape[-1]]
    grid = arr.reshape(1, *arr.shape) if arr.ndim == 2 else arr
    out = np.empty(grid.shape[:2], dtype=[(n, "<f4") for n in names])
    for i, n in enumerate(names):
        out[n] = grid[..., i]
    return out


def _stamp_parts(stamp: Any) -> tuple[int, int]:
    if hasattr(stamp, "sec") and hasattr(stamp, "nanosec"):
        return int(stamp.sec), int(stamp.nanosec)
    if isinstance(stamp, tuple):
        return int(stamp[0]), int(stamp[1])
    total = round(float(stamp) * 1e9)
    return total // 1_000_000_000, total % 1_000_000_000


def _field_specs(dtype: np.dtype) -> tuple[list[tuple[str, int, int, int]], bool]:
    """[(name, offset, datatype, count)] and is_bigendian of a structured dtype."""
    specs: list[tuple[str, int, int, int]] = []
    orders: set[str] = set()
    for name in dtype.names or ():
        sub, offset = dtype.fields[name][:2]  # type: ignore[index]
        base = sub.base
        code = _NUMPY_TO_DATATYPE.get(base.str[1:])
        if code is None:
            raise PointCloudError(f"field {name!r} of dtype {base} has no PointField datatype")
        if base.itemsize > 1:
            orders.add(
                ">"
                if base.byteorder == ">" or (base.byteorder == "=" and not np.little_endian)
                else "<"
            )
        specs.append((name, int(offset), code, int(np.prod(sub.shape, dtype=np.int64))))
    if len(orders) > 1:
        raise PointCloudError(f"fields mix byte orders: {dtype}")
    return specs, orders == {">"}


def array_to_pointcloud2(
    points: np.ndarray,
    frame_id: str,
    stamp: Any = 0.0,
    msg_type: Literal["rclpy", "rosbags"] | None = None,
) -> Any:
    """Build a sensor_msgs/PointCloud2 from points.

    Args:
        points: (N, 3) / (N, 4) numbers (x, y, z [, intensity], m; float32 fields at offsets
            0, 4, 8, 12), (H, W, 3|4) for an organised cloud, or a structured array whose
            dtype (field offsets, itemsize = point_step, byte order) is copied as it is.
        frame_id: the header's frame.
        stamp: float seconds, ``(sec, nanosec)`` or a Time-like object with sec / nanosec.
        msg_type: None or "rclpy" builds ``sensor_msgs.msg.PointCloud2`` (needs the ROS 2
            wheels); "rosbags" builds the rosbags type-store class (ROS 2 Kilted).
    """
    cloud = _as_structured(points)
    specs, bigendian = _field_specs(cloud.dtype)
    height, width = cloud.shape
    point_step = cloud.dtype.itemsize
    payload = np.ascontiguousarray(cloud).view(np.uint8).reshape(-1)
    names = cloud.dtype.names or ()
    is_dense = all(c in names for c in _XYZ) and bool(
        all(np.isfinite(cloud[c]).all() for c in _XYZ)
    )
    sec, nanosec = _stamp_parts(stamp)
    common = {
        "height": height,
        "width": width,
        "is_bigendian": bigendian,
        "point_step": point_step,
        "row_step": width * point_step,
        "is_dense": is_dense,
    }
    if msg_type in (None, "rclpy"):
        from builtin_interfaces.msg import Time
        from sensor_msgs.msg import PointCloud2, PointField
        from std_msgs.msg import Header

        msg = PointCloud2(
            header=Header(stamp=Time(sec=sec, nanosec=nanosec), frame_id=frame_id),
            fields=[PointField(name=n, offset=o, datatype=d, count=c) for n, o, d, c in specs],
            **common,
        )
        msg.data = array.array("B", payload.tobytes())
        return msg
    if msg_type == "rosbags":
        types = _rosbags_types()
        return types["sensor_msgs/msg/PointCloud2"](
            header=types["std_msgs/msg/Header"](
                stamp=types["builtin_interfaces/msg/Time"](sec=sec, nanosec=nanosec),
                frame_id=frame_id,
            ),
            fields=[
                types["sensor_msgs/msg/PointField"](name=n, offset=o, datatype=d, count=c)
                for n, o, d, c in specs
            ],
            data=payload.copy(),
            **common,
        )
    raise PointCloudError(f"unknown msg_type {msg_type!r}; expected None, 'rclpy' or 'rosbags'")


def _rosbags_types() -> dict[str, Any]:
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_KILTED).types
