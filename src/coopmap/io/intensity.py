"""Intensity scales of real LiDARs, brought to the simulator's reflectance range [0, 1].

The network was trained on reflectances in [0, 1]; drivers report other scales. Every
reader takes an ``intensity`` option (:data:`IntensityScale`):

==========  ====================================================================
``auto``    (default) guess from the values' type and range, as below
``unit``    already in [0, 1] (clipped)
``byte``    0..255 -> divided by 255
``u16``     0..65535 -> divided by 65535
``raw``     kept exactly as stored (no clipping)
==========  ====================================================================

What ``auto`` does, and the sources it is meant for:

==================================  ==============================  =================
source                              field, type, range              ``auto`` gives
==================================  ==============================  =================
coopmap simulator, KITTI ``.bin``   float32 reflectance 0..1        unchanged
nuScenes ``.pcd.bin``               float32 intensity 0..255        / 255 (always)
Velodyne (velodyne_driver), Livox   float32 intensity 0..255        / 255
Hesai (nebula, HesaiLidar_ROS_2)    uint8 or float32 0..255         / 255
Ouster (ouster-ros)                 uint16 ``reflectivity`` 0..255  / 255
Ouster 16-bit reflectivity/signal   uint16 or float32 > 255         / 65535
any uint8 field                     0..255                          / 255
==================================  ==============================  =================

For floats and 16-bit integers ``auto`` looks at the scan's largest finite value: at most
1 -> unit, at most 255 -> byte, else u16. A 0..255 sensor that sees only dark surfaces in
one scan (all values <= 1) would be taken as unit; pass the scale explicitly when you know
it. The result is float32, clipped to [0, 1] (``raw`` aside); NaN stays NaN.
"""

from __future__ import annotations

from typing import Literal

import numpy as np

from coopmap.errors import PointCloudError

__all__ = ["INTENSITY_FIELDS", "INTENSITY_SCALES", "IntensityScale", "normalize_intensity"]

IntensityScale = Literal["auto", "unit", "byte", "u16", "raw"]
INTENSITY_SCALES: tuple[str, ...] = ("auto", "unit", "byte", "u16", "raw")

INTENSITY_FIELDS: tuple[str, ...] = (
    "reflectivity",
    "intensity",
    "reflectance",
    "remission",
    "i",
    "scalar_intensity",
)
"""Field names taken as the intensity, first match wins: Ouster's calibrated
``reflectivity`` before its ``intensity`` (signal photons); CloudCompare's PLY
``scalar_Intensity`` is matched case-insensitively."""

_DIVISOR = {"unit": 1.0, "byte": 255.0, "u16": 65535.0}


def normalize_intensity(values: np.ndarray, scale: str = "auto") -> np.ndarray:
    """Intensities of one scan -> float32 on the [0, 1] scale (see the module docstring).

    Args:
        values: (N,) numbers as the source stores them (the dtype matters for ``auto``).
        scale: one of :data:`INTENSITY_SCALES`.

    Raises:
        PointCloudError: unknown ``scale``.
    """
    if scale not in INTENSITY_SCALES:
        raise PointCloudError(
            f"unknown intensity scale {scale!r}; expected one of {', '.join(INTENSITY_SCALES)}"
        )
    arr = np.asarray(values)
    out = arr.astype(np.float32)
    if scale == "raw" or out.size == 0:
        return out
    if scale == "auto":
        scale = _guess(arr, out)
    out /= np.float32(_DIVISOR[scale])
    np.clip(out, 0.0, 1.0, out=out)
    return out


def _guess(arr: np.ndarray, as_float: np.ndarray) -> str:
    if arr.dtype.kind in "iu" and arr.dtype.itemsize == 1:
        return "byte"
    finite = as_float[np.isfinite(as_float)]
    top = float(finite.max()) if finite.size else 0.0
    if top <= 1.0 and arr.dtype.kind == "f":
        return "unit"
    if top <= 255.0:
        return "byte"
    return "u16"
