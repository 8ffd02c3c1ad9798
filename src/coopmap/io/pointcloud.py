"""Point-cloud files: KITTI ``.bin``, NumPy ``.npy`` and PCD (ascii / binary / binary_compressed).

Every reader ends in the same array: (N, 4) float32 ``[x, y, z, intensity]`` in the sensor
frame, metres (intensity 0 where the file has none). Rows are kept as stored, NaN
included; dropping invalid points is the BEV encoder's job.

PCD files are read field by field into a NumPy structured array first
(:func:`read_pcd`), so fields of any size, type and count work, and padding fields
(named ``_``, as PCL writes them) are skipped. ``binary_compressed`` data are LZF
(liblzf format) over a field-major layout: all values of the first field, then the second.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from numpy.lib.recfunctions import repack_fields

from coopmap.errors import PointCloudError

__all__ = [
    "PCD_ENCODINGS",
    "lzf_compress",
    "lzf_decompress",
    "read_pcd",
    "read_points",
    "structured_to_points",
    "write_pcd",
    "write_points",
]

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
# PCD
# ------------------------------------------------------------------------------------------
def _parse_pcd_header(path: Path, raw: bytes) -> tuple[dict[str, list[str]], str, int]:
    """Return (header fields, DATA encoding, byte offset of the payload)."""
    header: dict[str, list[str]] = {}
    pos = 0
    while True:
        end = raw.find(b"\n", pos)
        if end < 0 or end > _MAX_HEADER_BYTES:
            raise PointCloudError(
                f"{path}: PCD header has no DATA line (truncated or not a PCD file)"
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
                    f"{path}: unknown PCD DATA encoding {values[0]!r}; expected one of {', '.join(PCD_ENCODINGS)}"
                )
            return header, encoding, pos
        if key not in _HEADER_KEYS:
            raise PointCloudError(f"{path}: unknown PCD header line {line!r}")
        header[key] = values


def _pcd_dtype(path: Path, header: dict[str, list[str]]) -> tuple[np.dtype, int]:
    """Structured dtype of one PCD point (packed, little-endian) and the number of points."""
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
    if n_points < 0 or any(c < 1 for c in count_ints):
        raise PointCloudError(
            f"{path}: PCD header has POINTS {n_points} or a COUNT below 1 ({counts})"
        )
    fields: list[tuple[str, str] | tuple[str, str, tuple[int]]] = []
    seen: set[str] = set()
    for name, typ, size, count in zip(names, types, size_ints, count_ints, strict=True):
        kind = _PCD_TO_NUMPY.get((typ.upper(), size))
        if kind is None:
            raise PointCloudError(
                f"{path}: unknown PCD field type TYPE {typ} SIZE {size} for field {name!r}"
            )
        # padding fields ("_") may repeat: give each a unique name, dropped after reading
        unique = f"{_PAD}{len(fields)}" if name == "_" else name
        if unique in seen:
            raise PointCloudError(f"{path}: PCD field {name!r} appears twice")
        seen.add(unique)
        fields.append((unique, "<" + kind) if count == 1 else (unique, "<" + kind, (count,)))
    return np.dtype(fields), n_points


def read_pcd(path: str | Path) -> np.ndarray:
    """Read a PCD file into a structured array of shape (POINTS,), one named field per PCD field.

    Works for ascii, binary and binary_compressed data and fields of any size (1, 2, 4, 8
    bytes), type (I, U, F) and count. Padding fields named ``_`` are dropped. Organised
    clouds (HEIGHT > 1) come back flattened row by row.

    Raises:
        PointCloudError: the file is missing, truncated, or its header or data are invalid;
            the message names the file and the problem.
    """
    p = Path(path)
    try:
        raw = p.read_bytes()
    except OSError as err:
        raise PointCloudError(f"cannot read point-cloud file {p}: {err.strerror}") from None
    header, encoding, offset = _parse_pcd_header(p, raw)
    dtype, n = _pcd_dtype(p, header)
    if encoding == "binary":
        need = n * dtype.itemsize
        if len(raw) - offset < need:
            raise PointCloudError(
                f"{p}: truncated PCD binary data: {len(raw) - offset} bytes for {n} points of "
                f"{dtype.itemsize} bytes ({need} needed)"
            )
        arr = np.frombuffer(raw, dtype=dtype, count=n, offset=offset).copy()
    elif encoding == "binary_compressed":
        arr = _read_binary_compressed(p, raw, offset, dtype, n)
    else:
        arr = _read_ascii(p, raw[offset:], dtype, n)
    keep = [name for name in dtype.names or () if not name.startswith(_PAD)]
    return repack_fields(arr[keep]) if len(keep) != len(dtype.names or ()) else arr


def _read_binary_compressed(
    p: Path, raw: bytes, offset: int, dtype: np.dtype, n: int
) -> np.ndarray:
    if len(raw) - offset < 8:
        raise PointCloudError(
            f"{p}: truncated PCD binary_compressed data: no size words after the header"
        )
    compressed_size, raw_size = np.frombuffer(raw, dtype="<u4", count=2, offset=offset).tolist()
    start = offset + 8
    if len(raw) - start < compressed_size:
        raise PointCloudError(
            f"{p}: truncated PCD binary_compressed data: {len(raw) - start} of {compressed_size} compressed bytes"
        )
    if raw_size != n * dtype.itemsize:
        raise PointCloudError(
            f"{p}: PCD binary_compressed data hold {raw_size} bytes, {n} points of {dtype.itemsize} bytes "
            f"need {n * dtype.itemsize}"
        )
    try:
        payload = (
            lzf_decompress(memoryview(raw)[start : start + compressed_size], raw_size) if n else b""
        )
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


def _read_ascii(p: Path, body: bytes, dtype: np.dtype, n: int) -> np.ndarray:
    tokens = body.split()
    names = dtype.names or ()
    widths = [int(np.prod(dtype.fields[name][0].shape, dtype=np.int64)) for name in names]  # type: ignore[index]
    per_point = sum(widths)
    if len(tokens) < n * per_point:
        raise PointCloudError(
            f"{p}: truncated PCD ascii data: {len(tokens)} values for {n} points of {per_point} values"
        )
    table = np.array(tokens[: n * per_point], dtype=object).reshape(n, per_point)
    arr = np.empty(n, dtype=dtype)
    col = 0
    for name, width in zip(names, widths, strict=True):
        base = dtype.fields[name][0].base  # type: ignore[index]
        cells = table[:, col : col + width].astype(str)
        try:
            values = (
                cells.astype(np.float64).astype(base) if base.kind == "f" else cells.astype(base)
            )
        except ValueError as err:
            raise PointCloudError(f"{p}: bad value in PCD ascii field {name!r}: {err}") from None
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
def structured_to_points(arr: np.ndarray, source: str = "<array>") -> np.ndarray:
    """(N,) structured array with fields x, y, z [, intensity] -> (N, 4) float32.

    Intensity is 0 where the array has no ``intensity`` (or ``i``) field.
    """
    names = arr.dtype.names or ()
    missing = [c for c in ("x", "y", "z") if c not in names]
    if missing:
        raise PointCloudError(
            f"{source}: point cloud has no {'/'.join(missing)} field (fields: {', '.join(names)})"
        )
    flat = arr.reshape(-1)
    out = np.zeros((len(flat), 4), dtype=np.float32)
    for i, name in enumerate(("x", "y", "z")):
        out[:, i] = flat[name]
    inten = "intensity" if "intensity" in names else ("i" if "i" in names else None)
    if inten is not None:
        out[:, 3] = flat[inten]
    return out


def read_points(path: str | Path) -> np.ndarray:
    """Read a point-cloud file into (N, 4) float32 ``[x, y, z, intensity]``, sensor frame, m.

    Formats, chosen by suffix: ``.bin`` (KITTI: packed float32 x 4 per point), ``.npy``
    ((N, 3) / (N, >= 4) numbers or a structured array with x, y, z [, intensity]) and
    ``.pcd`` (any PCD v0.7). Rows with NaN are kept.

    Raises:
        PointCloudError: unknown suffix, unreadable, truncated or malformed file.
    """
    p = Path(path)
    suffix = p.suffix.lower()
    if suffix == ".pcd":
        return structured_to_points(read_pcd(p), str(p))
    if suffix == ".bin":
        try:
            raw = p.read_bytes()
        except OSError as err:
            raise PointCloudError(f"cannot read point-cloud file {p}: {err.strerror}") from None
        if len(raw) % 16:
            raise PointCloudError(
                f"{p}: KITTI .bin size {len(raw)} bytes is not a multiple of 16 (float32 x, y, z, intensity)"
            )
        return np.frombuffer(raw, dtype="<f4").reshape(-1, 4).astype(np.float32)
    if suffix == ".npy":
        try:
            arr = np.load(p, allow_pickle=False)
        except (OSError, ValueError) as err:
            raise PointCloudError(f"cannot read point-cloud file {p}: {err}") from None
        if arr.dtype.names:
            return structured_to_points(arr, str(p))
        if arr.ndim != 2 or arr.shape[1] < 3 or arr.dtype.kind not in "iuf":
            raise PointCloudError(
                f"{p}: .npy must hold (N, >= 3) numbers, got {arr.dtype} of shape {arr.shape}"
            )
        out = np.zeros((len(arr), 4), dtype=np.float32)
        out[:, : min(4, arr.shape[1])] = arr[:, :4]
        return out
    raise PointCloudError(
        f"{p}: unknown point-cloud format {p.suffix!r}; expected .bin, .npy or .pcd"
    )


def write_points(path: str | Path, points: np.ndarray, encoding: str = "binary") -> None:
    """Write (N, 3) / (N, 4) points as ``.bin`` (float32 x 4), ``.npy`` (float32 (N, 4)) or ``.pcd``.

    ``encoding`` applies to PCD only ("ascii", "binary", "binary_compressed"); the PCD
    fields are float32 ``x y z intensity``. A structured array may be given for PCD.
    """
    p = Path(path)
    suffix = p.suffix.lower()
    arr = np.asarray(points)
    if suffix == ".pcd":
        write_pcd(p, arr if arr.dtype.names else _as_points4(arr, p), encoding=encoding)
        return
    pts = _as_points4(arr, p)
    if suffix == ".bin":
        p.write_bytes(pts.astype("<f4").tobytes())
    elif suffix == ".npy":
        np.save(p, pts)
    else:
        raise PointCloudError(
            f"{p}: unknown point-cloud format {p.suffix!r}; expected .bin, .npy or .pcd"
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
