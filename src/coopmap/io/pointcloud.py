"""Point-cloud files: PCD, KITTI ``.bin``, nuScenes ``.pcd.bin``, PLY and NumPy ``.npy``.

Every reader ends in the same array: (N, 4) float32 ``[x, y, z, intensity]`` in the sensor
frame, metres, intensity on the [0, 1] scale (:mod:`coopmap.io.intensity`; 0 where the
file has none). Rows are kept as stored, NaN included; dropping invalid points is the BEV
encoder's job.

PCD files are read field by field into a NumPy structured array first
(:func:`read_pcd`), so fields of any size, type, count and order work, and padding fields
(named ``_``, as PCL writes them) and fields with ``COUNT 0`` are skipped.
``binary_compressed`` data are LZF (liblzf format) over a field-major layout: all values
of the first field, then the second.

Bounded resources: no reader allocates more than its header (or the file size) promises.
Headers are read from the first 64 KiB only; ``POINTS x point size`` (PCD), the vertex
count (PLY), the file size (``.bin``) and the array shape (``.npy``, memory-mapped) are
checked against the file and against ``max_points`` (:data:`MAX_POINTS`) before the data
are read, and only the bytes the points need are read. Every error is one line that names
the file.
"""

from __future__ import annotations

import logging
import stat
from collections.abc import Sequence
from pathlib import Path
from typing import BinaryIO

import numpy as np
from numpy.lib.recfunctions import repack_fields

from coopmap.errors import PointCloudError
from coopmap.io.intensity import INTENSITY_FIELDS, normalize_intensity

__all__ = [
    "MAX_POINTS",
    "PCD_ENCODINGS",
    "POINT_SUFFIXES",
    "intensity_field",
    "lzf_compress",
    "lzf_decompress",
    "read_pcd",
    "read_points",
    "structured_to_points",
    "write_pcd",
    "write_points",
]

_log = logging.getLogger(__name__)

MAX_POINTS: int = 1 << 25
"""Largest point count a reader accepts by default (33.5 M points, 537 MB as (N, 4) float32):
a single scan of any LiDAR is far below it, a 2 GB sparse file far above."""

POINT_SUFFIXES: tuple[str, ...] = (".pcd", ".bin", ".pcd.bin", ".ply", ".npy")
"""File names :func:`read_points` reads (``.pcd.bin``: nuScenes)."""

PCD_ENCODINGS: tuple[str, ...] = ("ascii", "binary", "binary_compressed")

# (TYPE, SIZE) of a PCD field -> NumPy kind; the byte order of PCD data is little-endian.
_PCD_TO_NUMPY: dict[tuple[str, int], str] = {
    ("I", 1): "i1",
    ("I", 2): "i2",
    ("I", 4): "i4",
    ("I", 8): "i8",
    ("U", 1): "u1",
    ("U", 2): "u2",
    ("U", 4): "u4",
    ("U", 8): "u8",
    ("F", 2): "f2",
    ("F", 4): "f4",
    ("F", 8): "f8",
}
_NUMPY_KIND_TO_PCD = {"i": "I", "u": "U", "f": "F"}
_HEADER_KEYS = (
    "VERSION",
    "FIELDS",
    "SIZE",
    "TYPE",
    "COUNT",
    "WIDTH",
    "HEIGHT",
    "VIEWPOINT",
    "POINTS",
)
_MAX_HEADER_BYTES = 1 << 16
_PAD = "__pad"  # internal name prefix of PCD padding fields ("_")


# ------------------------------------------------------------------------------------------
# LZF (liblzf's format, as PCL's binary_compressed uses it)
# ------------------------------------------------------------------------------------------
def lzf_decompress(data: bytes | memoryview, expected_size: int) -> bytes:
    """Decompress an LZF stream that must expand to exactly ``expected_size`` bytes.

    A control byte ``c < 32`` starts a literal run of ``c + 1`` bytes; otherwise it is a
    back reference of length ``(c >> 5) + 2`` (7 means "add the next byte") at distance
    ``((c & 31) << 8) + next byte + 1``. Raises ValueError on a corrupt stream.
    """
    src = bytes(data)
    n = len(src)
    out = bytearray()
    ip = 0
    while ip < n:
        ctrl = src[ip]
        ip += 1
        if ctrl < 32:
            length = ctrl + 1
            if ip + length > n:
                raise PointCloudError(
                    f"LZF literal run of {length} bytes overruns the input at byte {ip}"
                )
            out += src[ip : ip + length]
            ip += length
            continue
        length = ctrl >> 5
        if length == 7:
            if ip >= n:
                raise PointCloudError("LZF stream ends inside a back reference")
            length += src[ip]
            ip += 1
        if ip >= n:
            raise PointCloudError("LZF stream ends inside a back reference")
        ref = len(out) - ((ctrl & 0x1F) << 8) - src[ip] - 1
        ip += 1
        length += 2
        if ref < 0:
            raise PointCloudError(f"LZF back reference points {-ref} bytes before the output start")
        dist = len(out) - ref
        if dist >= length:
            out += out[ref : ref + length]
        else:  # overlapping copy: the last `dist` bytes repeat
            chunk = bytes(out[ref:])
            reps, rest = divmod(length, dist)
            out += chunk * reps + chunk[:rest]
        if len(out) > expected_size:
            break
    if len(out) != expected_size:
        raise PointCloudError(f"LZF data expand to {len(out)} bytes, expected {expected_size}")
    return bytes(out)


def lzf_compress(data: bytes | memoryview) -> bytes:
    """Compress ``data`` in liblzf's format (greedy matcher, 8 KiB window, matches 3..264 bytes)."""
    src = bytes(data)
    n = len(src)
    out = bytearray()
    table: dict[bytes, int] = {}
    lit_start = 0
    ip = 0

    def flush_literals(start: int, end: int) -> None:
        while start < end:
            run = min(32, end - start)
            out.append(run - 1)
            out.extend(src[start : start + run])
            start += run

    while ip + 2 < n:
        key = src[ip : ip + 3]
        ref = table.get(key)
        table[key] = ip
        if ref is not None and ip - ref - 1 < 8192:
            max_len = min(264, n - ip)
            length = 3
            # extend the match in 8-byte steps, then byte by byte
            while (
                length + 8 <= max_len
                and src[ref + length : ref + length + 8] == src[ip + length : ip + length + 8]
            ):
                length += 8
            while length < max_len and src[ref + length] == src[ip + length]:
                length += 1
            flush_literals(lit_start, ip)
            off = ip - ref - 1
            code = length - 2
            if code < 7:
                out.append((code << 5) | (off >> 8))
            else:
                out.append((7 << 5) | (off >> 8))
                out.append(code - 7)
            out.append(off & 0xFF)
            ip += length
            lit_start = ip
        else:
            ip += 1
    flush_literals(lit_start, n)
    return bytes(out)


# ------------------------------------------------------------------------------------------
# opening files with bounded memory
# ------------------------------------------------------------------------------------------
def _open_regular(p: Path) -> tuple[BinaryIO, int]:
    """Open ``p`` for reading; (file, size in bytes). One-line errors for what is not a file."""
    try:
        st = p.stat()
    except FileNotFoundError:
        if p.is_symlink():
            raise PointCloudError(f"{p} is a dangling symbolic link") from None
        raise PointCloudError(f"point-cloud file {p} does not exist") from None
    except OSError as err:
        raise PointCloudError(f"cannot read point-cloud file {p}: {err.strerror}") from None
    if stat.S_ISDIR(st.st_mode):
        raise PointCloudError(f"{p} is a directory, not a point-cloud file")
    if not stat.S_ISREG(st.st_mode):
        raise PointCloudError(f"{p} is not a regular file (a FIFO, socket or device)")
    try:
        return p.open("rb"), st.st_size
    except OSError as err:
        raise PointCloudError(f"cannot read point-cloud file {p}: {err.strerror}") from None


def _check_count(p: Path, n: int, max_points: int) -> None:
    if n > max_points:
        raise PointCloudError(
            f"{p}: {n} points exceed the limit of {max_points} (max_points); is it a single scan?"
        )


def _read_exact(f: BinaryIO, offset: int, size: int) -> bytes:
    f.seek(offset)
    return f.read(size)


# ------------------------------------------------------------------------------------------
# PCD
# ------------------------------------------------------------------------------------------
def _parse_pcd_header(path: Path, raw: bytes) -> tuple[dict[str, list[str]], str, int]:
    """Return (header fields, DATA encoding, byte offset of the payload) from the file's start."""
    header: dict[str, list[str]] = {}
    pos = 0
    while True:
        end = raw.find(b"\n", pos)
        if end < 0 or end > _MAX_HEADER_BYTES:
            raise PointCloudError(
                f"{path}: PCD header has no DATA line in its first {_MAX_HEADER_BYTES} bytes "
                "(truncated or not a PCD file)"
            )
        line = raw[pos:end].decode("ascii", errors="replace").strip()
        pos = end + 1
        if not line or line.startswith("#"):
            continue
        key, *values = line.split()
        key = key.upper()
        if key == "DATA":
            if not values:
                raise PointCloudError(f"{path}: PCD DATA line names no encoding")
            encoding = values[0].lower()
            if encoding not in PCD_ENCODINGS:
                raise PointCloudError(
                    f"{path}: unknown PCD DATA encoding {_cut(values[0])!r}; expected one of "
                    f"{', '.join(PCD_ENCODINGS)}"
                )
            return header, encoding, pos
        if key not in _HEADER_KEYS:
            raise PointCloudError(f"{path}: unknown PCD header line {_cut(line)!r}")
        header[key] = values


def _cut(text: str, limit: int = 120) -> str:
    return text if len(text) <= limit else text[:limit] + "..."


def _pcd_dtype(path: Path, header: dict[str, list[str]]) -> tuple[np.dtype, int]:
    """Structured dtype of one PCD point (packed, little-endian) and the number of points.

    Fields with ``COUNT 0`` take no bytes and are left out; padding fields named ``_`` are
    kept under internal names (dropped after reading).
    """
    for key in ("FIELDS", "SIZE", "TYPE", "WIDTH"):
        if key not in header:
            raise PointCloudError(f"{path}: PCD header lacks the {key} line")
    names, sizes, types = header["FIELDS"], header["SIZE"], header["TYPE"]
    counts = header.get("COUNT", ["1"] * len(names))
    if not (len(names) == len(sizes) == len(types) == len(counts)):
        raise PointCloudError(
            f"{path}: PCD header has {len(names)} FIELDS but {len(sizes)} SIZE, {len(types)} TYPE "
            f"and {len(counts)} COUNT entries"
        )
    try:
        width = int(header["WIDTH"][0])
        height = int(header.get("HEIGHT", ["1"])[0])
        n_points = int(header.get("POINTS", [str(width * height)])[0])
        size_ints = [int(s) for s in sizes]
        count_ints = [int(c) for c in counts]
    except (ValueError, IndexError):
        raise PointCloudError(
            f"{path}: PCD header has a non-integer WIDTH/HEIGHT/POINTS/SIZE/COUNT"
        ) from None
    if n_points < 0 or width < 0 or height < 0 or any(c < 0 for c in count_ints):
        raise PointCloudError(
            f"{path}: PCD header has a negative WIDTH {width}, HEIGHT {height}, POINTS "
            f"{n_points} or COUNT ({_cut(' '.join(counts))})"
        )
    if width * height != n_points:
        raise PointCloudError(
            f"{path}: PCD header says WIDTH {width} x HEIGHT {height} = {width * height} points "
            f"but POINTS {n_points}"
        )
    fields: list[tuple[str, str] | tuple[str, str, tuple[int]]] = []
    seen: set[str] = set()
    for k, (name, typ, size, count) in enumerate(
        zip(names, types, size_ints, count_ints, strict=True)
    ):
        kind = _PCD_TO_NUMPY.get((typ.upper(), size))
        if kind is None:
            raise PointCloudError(
                f"{path}: unknown PCD field type TYPE {_cut(typ)} SIZE {size} for field "
                f"{_cut(name)!r}"
            )
        if count == 0:  # takes no bytes
            continue
        # padding fields ("_") may repeat: give each a unique name, dropped after reading
        unique = f"{_PAD}{k}" if name == "_" else name
        if unique in seen:
            raise PointCloudError(f"{path}: PCD field {_cut(name)!r} appears twice")
        seen.add(unique)
        fields.append((unique, "<" + kind) if count == 1 else (unique, "<" + kind, (count,)))
    if not fields:
        raise PointCloudError(f"{path}: PCD header has no field with data (every COUNT is 0)")
    return np.dtype(fields), n_points


def read_pcd(path: str | Path, max_points: int = MAX_POINTS) -> np.ndarray:
    """Read a PCD file into a structured array of shape (POINTS,), one named field per PCD field.

    Works for ascii, binary and binary_compressed data, fields of any size (1, 2, 4, 8
    bytes), type (I, U, F), count and order. Padding fields named ``_`` and fields with
    ``COUNT 0`` are dropped. Organised clouds (HEIGHT > 1) come back flattened row by row.

    Memory stays bounded by the header's POINTS: only the header's first 64 KiB are read
    before it is checked, ``POINTS x point size`` is checked against the file size, and
    only the bytes the points need are read. Data for more points than POINTS give a
    logged warning (the first POINTS are read); WIDTH x HEIGHT != POINTS is an error.

    Args:
        max_points: more points than this are refused before anything is allocated.

    Raises:
        PointCloudError: the file is missing, not a regular file, too large, truncated, or
            its header or data are invalid; the one-line message names the file and the
            problem.
    """
    p = Path(path)
    f, size = _open_regular(p)
    with f:
        head = f.read(_MAX_HEADER_BYTES + 1)
        header, encoding, offset = _parse_pcd_header(p, head)
        dtype, n = _pcd_dtype(p, header)
        _check_count(p, n, max_points)
        avail = size - offset
        if encoding == "binary":
            need = n * dtype.itemsize
            if avail < need:
                raise PointCloudError(
                    f"{p}: truncated PCD binary data: {avail} bytes for {n} points of "
                    f"{dtype.itemsize} bytes ({need} needed)"
                )
            extra = (avail - need) // dtype.itemsize
            if extra:
                _log.warning(
                    "%s: the PCD data hold %d more points than POINTS %d; reading %d",
                    p, extra, n, n,
                )  # fmt: skip
            f.seek(offset)
            arr = np.fromfile(f, dtype=dtype, count=n) if n else np.zeros(0, dtype)
        elif encoding == "binary_compressed":
            arr = _read_binary_compressed(p, f, offset, avail, dtype, n)
        else:
            arr = _read_ascii(p, f, offset, avail, dtype, n)
    keep = [name for name in dtype.names or () if not name.startswith(_PAD)]
    return repack_fields(arr[keep]) if len(keep) != len(dtype.names or ()) else arr


def _read_binary_compressed(
    p: Path, f: BinaryIO, offset: int, avail: int, dtype: np.dtype, n: int
) -> np.ndarray:
    if avail < 8:
        raise PointCloudError(
            f"{p}: truncated PCD binary_compressed data: no size words after the header"
        )
    words = np.frombuffer(_read_exact(f, offset, 8), dtype="<u4", count=2)
    compressed_size, raw_size = (int(v) for v in words)
    if raw_size != n * dtype.itemsize:
        raise PointCloudError(
            f"{p}: PCD binary_compressed data hold {raw_size} bytes, {n} points of "
            f"{dtype.itemsize} bytes need {n * dtype.itemsize}"
        )
    if avail - 8 < compressed_size:
        raise PointCloudError(
            f"{p}: truncated PCD binary_compressed data: {avail - 8} of {compressed_size} "
            "compressed bytes"
        )
    try:
        payload = lzf_decompress(f.read(compressed_size), raw_size) if n else b""
    except ValueError as err:
        raise PointCloudError(f"{p}: corrupt PCD binary_compressed data: {err}") from None
    arr = np.empty(n, dtype=dtype)
    pos = 0
    for name in dtype.names or ():
        sub = dtype.fields[name][0]  # type: ignore[index]
        count = n * (sub.itemsize // sub.base.itemsize)
        arr[name] = np.frombuffer(payload, dtype=sub.base, count=count, offset=pos).reshape(
            arr[name].shape
        )
        pos += n * sub.itemsize
    return arr


_ASCII_BYTES_PER_VALUE = 40
"""Most bytes one ascii value plus its separator may take (longer data are not read)."""


def _read_ascii(
    p: Path, f: BinaryIO, offset: int, avail: int, dtype: np.dtype, n: int
) -> np.ndarray:
    names = dtype.names or ()
    widths = [int(np.prod(dtype.fields[name][0].shape, dtype=np.int64)) for name in names]  # type: ignore[index]
    per_point = sum(widths)
    need = n * per_point
    limit = need * _ASCII_BYTES_PER_VALUE + 4096
    body = _read_exact(f, offset, min(avail, limit))
    tokens = body.split(maxsplit=need) if need else []
    if len(tokens) < need:
        raise PointCloudError(
            f"{p}: truncated PCD ascii data: {len(tokens)} values for {n} points of "
            f"{per_point} values"
        )
    if avail > limit or (len(tokens) > need and len(tokens[need].split()) >= per_point):
        _log.warning("%s: the PCD ascii data go on past POINTS %d; reading %d points", p, n, n)
    table = np.array(tokens[:need], dtype=bytes).reshape(n, per_point)
    arr = np.empty(n, dtype=dtype)
    col = 0
    for name, width in zip(names, widths, strict=True):
        base = dtype.fields[name][0].base  # type: ignore[index]
        cells = table[:, col : col + width]
        try:
            values = (
                cells.astype(np.float64).astype(base) if base.kind == "f" else cells.astype(base)
            )
        except (ValueError, OverflowError) as err:
            raise PointCloudError(
                f"{p}: bad value in PCD ascii field {name!r}: {_cut(str(err))}"
            ) from None
        arr[name] = values.reshape(arr[name].shape)
        col += width
    return arr


def write_pcd(
    path: str | Path,
    data: np.ndarray,
    encoding: str = "binary",
    width: int | None = None,
    height: int = 1,
    viewpoint: Sequence[float] = (0, 0, 0, 1, 0, 0, 0),
) -> None:
    """Write ``data`` as a PCD v0.7 file.

    Args:
        data: a structured array (one PCD field per named field; integer and float fields of
            1/2/4/8 bytes, sub-array fields become COUNT > 1) or a plain (N, 3) / (N, 4) array,
            written as float32 ``x y z [intensity]``.
        encoding: "ascii", "binary" or "binary_compressed".
        width, height: organisation of the cloud; ``width * height`` must equal N
            (default ``width = N``, ``height = 1``).
    """
    p = Path(path)
    if encoding not in PCD_ENCODINGS:
        raise PointCloudError(
            f"{p}: unknown PCD encoding {encoding!r}; expected one of {', '.join(PCD_ENCODINGS)}"
        )
    arr = _as_structured(data).reshape(-1)
    n = len(arr)
    width = n if width is None else int(width)
    if width * height != n:
        raise PointCloudError(f"{p}: WIDTH {width} x HEIGHT {height} does not match {n} points")
    names = list(arr.dtype.names or ())
    sizes, types, counts = [], [], []
    for name in names:
        sub = arr.dtype[name]
        kind = _NUMPY_KIND_TO_PCD.get(sub.base.kind)
        if kind is None or (kind, sub.base.itemsize) not in _PCD_TO_NUMPY:
            raise PointCloudError(
                f"{p}: field {name!r} of dtype {sub} cannot be stored in a PCD file"
            )
        sizes.append(str(sub.base.itemsize))
        types.append(kind)
        counts.append(str(int(np.prod(sub.shape, dtype=np.int64))))
    # packed, little-endian, in the given field order
    packed_dtype = np.dtype(
        [(nm, arr.dtype[nm].base.newbyteorder("<"), arr.dtype[nm].shape) for nm in names]
    )
    packed = np.empty(n, dtype=packed_dtype)
    for name in names:
        packed[name] = arr[name]
    header = (
        "# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\n"
        f"FIELDS {' '.join(names)}\nSIZE {' '.join(sizes)}\nTYPE {' '.join(types)}\n"
        f"COUNT {' '.join(counts)}\nWIDTH {width}\nHEIGHT {height}\n"
        f"VIEWPOINT {' '.join(f'{v:g}' for v in viewpoint)}\nPOINTS {n}\nDATA {encoding}\n"
    ).encode("ascii")
    if encoding == "binary":
        body = packed.tobytes()
    elif encoding == "binary_compressed":
        columns = b"".join(np.ascontiguousarray(packed[name]).tobytes() for name in names)
        comp = lzf_compress(columns)
        body = np.array([len(comp), len(columns)], "<u4").tobytes() + comp
    else:
        body = _format_ascii(packed).encode("ascii")
    p.write_bytes(header + body)


def _format_ascii(arr: np.ndarray) -> str:
    """One line per point; NumPy's shortest round-trip text for every value."""
    if len(arr) == 0 or not arr.dtype.names:
        return ""
    cols = [arr[name].reshape(len(arr), -1).astype(str) for name in arr.dtype.names]
    table = np.concatenate(cols, axis=1)
    return "\n".join(" ".join(row) for row in table.tolist()) + "\n"


def _as_structured(data: np.ndarray) -> np.ndarray:
    arr = np.asarray(data)
    if arr.dtype.names:
        return arr
    if arr.ndim != 2 or arr.shape[1] not in (3, 4):
        raise PointCloudError(
            f"points must be a structured array or (N, 3) / (N, 4), got shape {arr.shape}"
        )
    names = ("x", "y", "z", "intensity")[: arr.shape[1]]
    out = np.empty(len(arr), dtype=[(nm, "<f4") for nm in names])
    for i, nm in enumerate(names):
        out[nm] = arr[:, i]
    return out


# ------------------------------------------------------------------------------------------
# the common (N, 4) array
# ------------------------------------------------------------------------------------------
def intensity_field(names: Sequence[str], wanted: str | None = None) -> str | None:
    """The field taken as intensity: ``wanted``, else the first of :data:`INTENSITY_FIELDS`
    present (case-insensitive), else None."""
    by_lower = {n.lower(): n for n in names}
    if wanted is not None:
        return by_lower.get(wanted.lower())
    for cand in INTENSITY_FIELDS:
        if cand in by_lower:
            return by_lower[cand]
    return None


def structured_to_points(
    arr: np.ndarray,
    source: str = "<array>",
    intensity: str = "auto",
    intensity_name: str | None = None,
) -> np.ndarray:
    """(N,) structured array with fields x, y, z [, intensity] -> (N, 4) float32.

    The intensity is the field ``intensity_name`` or the first of
    :data:`~coopmap.io.intensity.INTENSITY_FIELDS` present, scaled by ``intensity``
    (:func:`~coopmap.io.intensity.normalize_intensity`); 0 where there is none.
    """
    names = arr.dtype.names or ()
    missing = [c for c in ("x", "y", "z") if c not in names]
    if missing:
        raise PointCloudError(
            f"{source}: point cloud has no {'/'.join(missing)} field (fields: "
            f"{_cut(', '.join(names))})"
        )
    flat = arr.reshape(-1)
    out = np.zeros((len(flat), 4), dtype=np.float32)
    for i, name in enumerate(("x", "y", "z")):
        out[:, i] = _first(flat[name])
    inten = intensity_field(names, intensity_name)
    if intensity_name is not None and inten is None:
        raise PointCloudError(
            f"{source}: no intensity field {intensity_name!r} (fields: {_cut(', '.join(names))})"
        )
    if inten is not None:
        out[:, 3] = normalize_intensity(_first(flat[inten]), intensity)
    return out


def _first(values: np.ndarray) -> np.ndarray:
    """A field's values, its first element where it has COUNT > 1."""
    return values.reshape(len(values), -1)[:, 0] if values.ndim > 1 else values


def _read_bin(p: Path, columns: int, max_points: int) -> np.ndarray:
    """Packed little-endian float32 records of ``columns`` values (KITTI 4, nuScenes 5)."""
    f, size = _open_regular(p)
    with f:
        record = 4 * columns
        if size % record:
            hint = " (a nuScenes sweep must be named *.pcd.bin)" if columns == 4 else ""
            kind = "KITTI .bin" if columns == 4 else "nuScenes .pcd.bin"
            raise PointCloudError(
                f"{p}: {kind} size {size} bytes is not a multiple of {record} "
                f"({columns} float32 per point){hint}"
            )
        n = size // record
        _check_count(p, n, max_points)
        return np.fromfile(f, dtype="<f4", count=n * columns).reshape(n, columns)


def _read_npy(p: Path, max_points: int) -> np.ndarray:
    """A .npy array, memory-mapped so its shape is checked before anything is read."""
    f, _size = _open_regular(p)
    f.close()
    try:
        arr = np.load(p, mmap_mode="r", allow_pickle=False)
    except (OSError, ValueError, EOFError) as err:
        raise PointCloudError(f"cannot read point-cloud file {p}: {_cut(str(err))}") from None
    if not isinstance(arr, np.ndarray):
        raise PointCloudError(f"{p}: .npy holds no array")
    _check_count(p, int(arr.shape[0]) if arr.ndim else 0, max_points)
    return arr


def _read_ply(p: Path, max_points: int) -> np.ndarray:
    """The ``vertex`` element of a PLY file (ascii or binary) as a structured array."""
    from plyfile import PlyData, PlyHeaderParseError, PlyParseError

    f, _size = _open_regular(p)
    with f:
        head = f.read(_MAX_HEADER_BYTES)
        end = head.find(b"end_header")
        if not head.startswith(b"ply") or end < 0:
            raise PointCloudError(
                f"{p}: not a PLY file (no 'ply' ... 'end_header' header in the first "
                f"{_MAX_HEADER_BYTES} bytes)"
            )
        n = 0
        for line in head[:end].decode("ascii", errors="replace").splitlines():
            parts = line.split()
            if len(parts) == 3 and parts[0] == "element" and parts[1] == "vertex":
                try:
                    n = int(parts[2])
                except ValueError:
                    raise PointCloudError(
                        f"{p}: PLY vertex count {_cut(parts[2])!r} is not an integer"
                    ) from None
        _check_count(p, n, max_points)
        f.seek(0)
        try:
            ply = PlyData.read(f, mmap=False)
        except (PlyParseError, PlyHeaderParseError, ValueError, EOFError, OSError) as err:
            raise PointCloudError(f"{p}: invalid PLY file: {_cut(str(err))}") from None
    try:
        vertex = ply["vertex"]
    except KeyError:
        raise PointCloudError(f"{p}: PLY file has no vertex element") from None
    return np.asarray(vertex.data)


def read_points(
    path: str | Path,
    intensity: str = "auto",
    intensity_name: str | None = None,
    max_points: int = MAX_POINTS,
) -> np.ndarray:
    """Read a point-cloud file into (N, 4) float32 ``[x, y, z, intensity]``, sensor frame, m.

    Formats, chosen by the name:

    ==============  ==============================================================
    ``*.pcd``       any PCD v0.7 (:func:`read_pcd`: any field order, padding, COUNT 0)
    ``*.pcd.bin``   nuScenes: packed float32 x y z intensity (0..255) ring
    ``*.bin``       KITTI: packed float32 x y z reflectance (0..1)
    ``*.ply``       PLY, ascii or binary: the ``vertex`` element's x y z [intensity]
    ``*.npy``       (N, 3) / (N, >= 4) numbers, or a structured array with x y z
    ==============  ==============================================================

    Args:
        intensity: the intensity scale (:mod:`coopmap.io.intensity`): "auto" (by the
            values' type and range; nuScenes: 0..255), "unit", "byte", "u16" or "raw".
        intensity_name: the field to take as intensity (PCD, PLY, structured .npy);
            None = the first of ``reflectivity``, ``intensity``, ``reflectance``,
            ``remission``, ``i``, ``scalar_intensity`` present.
        max_points: larger files are refused before anything is allocated.

    Rows with NaN are kept.

    Raises:
        PointCloudError: unknown suffix, unreadable, too large, truncated or malformed file.
    """
    p = Path(path)
    name = p.name.lower()
    if name.endswith(".pcd"):
        return structured_to_points(read_pcd(p, max_points), str(p), intensity, intensity_name)
    if name.endswith(".pcd.bin"):
        rec = _read_bin(p, 5, max_points)
        out = np.array(rec[:, :4], dtype=np.float32)
        out[:, 3] = normalize_intensity(rec[:, 3], "byte" if intensity == "auto" else intensity)
        return out
    if name.endswith(".bin"):
        out = np.array(_read_bin(p, 4, max_points), dtype=np.float32)
        out[:, 3] = normalize_intensity(out[:, 3], intensity)
        return out
    if name.endswith(".ply"):
        return structured_to_points(_read_ply(p, max_points), str(p), intensity, intensity_name)
    if name.endswith(".npy"):
        arr = _read_npy(p, max_points)
        if arr.dtype.names:
            return structured_to_points(np.asarray(arr), str(p), intensity, intensity_name)
        if arr.ndim != 2 or arr.shape[1] < 3 or arr.dtype.kind not in "iuf":
            raise PointCloudError(
                f"{p}: .npy must hold (N, >= 3) numbers, got {arr.dtype} of shape {arr.shape}"
            )
        out = np.zeros((len(arr), 4), dtype=np.float32)
        out[:, : min(4, arr.shape[1])] = arr[:, :4]
        if arr.shape[1] >= 4:
            out[:, 3] = normalize_intensity(np.asarray(arr[:, 3]), intensity)
        return out
    raise PointCloudError(
        f"{p}: unknown point-cloud format {p.suffix!r}; expected {', '.join(POINT_SUFFIXES)}"
    )


def write_points(path: str | Path, points: np.ndarray, encoding: str = "binary") -> None:
    """Write points as ``.bin`` (float32 x 4), ``.pcd.bin`` (nuScenes float32 x 5, ring 0),
    ``.npy`` (float32 (N, 4)), ``.ply`` (binary little-endian float32 x y z intensity;
    ``encoding="ascii"`` for ascii) or ``.pcd``.

    ``encoding`` applies to PCD ("ascii", "binary", "binary_compressed") and PLY; the PCD
    fields are float32 ``x y z intensity``. A structured array may be given for PCD.
    Values are written as given (no intensity scaling).
    """
    p = Path(path)
    name = p.name.lower()
    arr = np.asarray(points)
    if name.endswith(".pcd"):
        write_pcd(p, arr if arr.dtype.names else _as_points4(arr, p), encoding=encoding)
        return
    pts = _as_points4(arr, p)
    if name.endswith(".pcd.bin"):
        rec = np.zeros((len(pts), 5), "<f4")
        rec[:, :4] = pts
        p.write_bytes(rec.tobytes())
    elif name.endswith(".bin"):
        p.write_bytes(pts.astype("<f4").tobytes())
    elif name.endswith(".npy"):
        np.save(p, pts)
    elif name.endswith(".ply"):
        from plyfile import PlyData, PlyElement

        vertex = np.zeros(len(pts), dtype=[(n, "<f4") for n in ("x", "y", "z", "intensity")])
        for i, n in enumerate(("x", "y", "z", "intensity")):
            vertex[n] = pts[:, i]
        PlyData([PlyElement.describe(vertex, "vertex")], text=encoding == "ascii").write(str(p))
    else:
        raise PointCloudError(
            f"{p}: unknown point-cloud format {p.suffix!r}; expected {', '.join(POINT_SUFFIXES)}"
        )


def _as_points4(arr: np.ndarray, p: Path) -> np.ndarray:
    if arr.dtype.names:
        return structured_to_points(arr, str(p))
    if arr.ndim != 2 or arr.shape[1] not in (3, 4) or arr.dtype.kind not in "iuf":
        raise PointCloudError(
            f"{p}: points must be (N, 3) or (N, 4) numbers, got {arr.dtype} of shape {arr.shape}"
        )
    out = np.zeros((len(arr), 4), dtype=np.float32)
    out[:, : arr.shape[1]] = arr
    return out
