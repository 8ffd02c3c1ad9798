"""``coopmap detect``: run the detector on point-cloud files; write boxes and a picture per scan.

The command body is split so that any scan source can reuse it: a source is an iterable
of ``(name, points)`` pairs ((N, 4) float32, sensor frame, m), and :func:`detect_scans`
runs one :class:`coopmap.detect.Detector` over it and writes ``<name>.txt`` and
``<name>.png`` per scan. :func:`file_scans` is the source for files; a rosbag source
(``--bag B --topic T``) plugs in the same way.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, TypeVar

import typer

from coopmap.cli.options import Device, ScoreThreshold, Weights, check_weights, reflow
from coopmap.detect import SCORE_THRESHOLD, check_backend
from coopmap.errors import ModelError

if TYPE_CHECKING:
    import numpy as np

    from coopmap.detect import Detection, DetectorConfig

T = TypeVar("T")

__all__ = [
    "SCAN_SUFFIXES",
    "detect_scans",
    "detector_config",
    "file_scans",
    "register",
    "render_detection",
    "scan_files",
    "scan_names",
]

SCAN_SUFFIXES: tuple[str, ...] = (".bin", ".pcd", ".npy", ".ply")  # .bin includes .pcd.bin
"""Point-cloud files ``coopmap detect`` reads (via :func:`coopmap.io.read_points`)."""

EPILOG = """Examples:

  coopmap detect src/coopmap/data/real/xt32_office.pcd --out runs/detect      # a real scan

  coopmap detect data/test/lidar --out runs/detect_test --score-threshold 0.4

  coopmap detect --bag r2b_hallway --topic /pandar_xt_32_0_lidar --out runs/r2b   # a rosbag2

Writes OUT/<stem>.txt (class_id x y z w l h yaw score per line, levelled frame: floor at
z = -0.5 m, m / rad), OUT/detect.json (the floor of each scan: height, roll, pitch, source)
and OUT/<stem>.png (BEV with the boxes | segmentation with the boxes, class legend below).
"""


# --------------------------------------------------------------------------- sources
def scan_files(path: Path) -> list[Path]:
    """The scans named by ``path``: the file itself, or the .bin/.pcd/.npy files in a
    directory (sorted; a dataset split's ``lidar/`` folder when the directory has none).

    In a directory every entry with a scan suffix is listed, also a FIFO or a dangling
    link, so that the batch reports it instead of passing over it.

    Raises:
        PointCloudError: the path is missing (or a dangling link, a FIFO ...), has another
            suffix, or holds no scans.
    """
    from coopmap.errors import PointCloudError, file_problem

    if not path.is_dir():
        problem = file_problem(path)
        if problem is not None:
            raise PointCloudError(f"{path} {problem}")
        if path.suffix.lower() not in SCAN_SUFFIXES:
            raise PointCloudError(
                f"{path}: unknown point-cloud format {path.suffix!r}; expected one of {SCAN_SUFFIXES}"
            )
        return [path]
    for folder in (path, path / "lidar"):
        files = sorted(
            p for p in folder.glob("*") if not p.is_dir() and p.suffix.lower() in SCAN_SUFFIXES
        )
        if files:
            return files
    raise PointCloudError(f"{path} holds no {'/'.join(SCAN_SUFFIXES)} scans")


def scan_names(paths: Iterable[Path]) -> list[str]:
    """Output names of scan files: the stem, or the whole file name where two files share
    a stem (``s.bin`` and ``s.npy`` give ``s.bin`` and ``s.npy``, so neither result is
    written over the other).

    Raises:
        PointCloudError: two files still share a name (the same name in two folders).
    """
    from collections import Counter

    from coopmap.errors import PointCloudError

    paths = list(paths)
    stems = Counter(p.stem for p in paths)
    names = [p.stem if stems[p.stem] == 1 else p.name for p in paths]
    repeated = sorted(n for n, k in Counter(names).items() if k > 1)
    if repeated:
        raise PointCloudError(f"several scans would write the same outputs: {repeated[:5]}")
    return names


def file_scans(
    paths: Iterable[Path], failures: list[tuple[str, str]] | None = None
) -> Iterator[tuple[str, np.ndarray]]:
    """Yield ``(name, points)`` for each file (names by :func:`scan_names`), read with
    :func:`coopmap.io.read_points`.

    With a ``failures`` list, a file that cannot be read (:class:`CoopmapError`) is
    appended as ``(name, reason)`` and passed over; without one, the error is raised.
    """
    from coopmap.io import read_points

    paths = list(paths)
    for name, p in zip(scan_names(paths), paths, strict=True):
        points = _attempt(name, read_points, p, failures=failures)
        if points is not None:
            yield name, points


def _attempt(
    name: str, step: Callable[..., T], *args: Any, failures: list[tuple[str, str]] | None
) -> T | None:
    """``step(*args)``; with a ``failures`` list a :class:`CoopmapError` is appended as
    ``(name, reason)`` and None returned (the batch goes on), without one it is raised."""
    from coopmap.errors import CoopmapError

    try:
        return step(*args)
    except CoopmapError as err:
        if failures is None:
            raise
        failures.append((name, str(err)))
        return None


# --------------------------------------------------------------------------- output
def _legend(width: int) -> np.ndarray:
    """(h, width, 3) uint8 strip of class colour swatches with their names."""
    import numpy as np
    from PIL import Image, ImageDraw, ImageFont

    from coopmap.classes import CLASSES

    font = ImageFont.load_default(size=12)
    per_row = max(1, width // 120)
    rows = -(-len(CLASSES) // per_row)
    img = Image.new("RGB", (width, 8 + 18 * rows), (20, 20, 20))
    draw = ImageDraw.Draw(img)
    for k, c in enumerate(CLASSES):
        x, y = 6 + (k % per_row) * 120, 5 + (k // per_row) * 18
        draw.rectangle([x, y + 2, x + 11, y + 13], fill=c.color)
        draw.text((x + 16, y), c.name, fill=(230, 230, 230), font=font)
    return np.asarray(img).copy()


def render_detection(detection: Detection, geometry: Any, panel: int = 608) -> np.ndarray:
    """One picture of a detection: BEV with boxes | segmentation with boxes, legend below.

    Args:
        detection: the result; its ``bev`` (3, H, W) must be kept.
        geometry: the BEV input grid (:attr:`coopmap.detect.Detector.geometry`).
        panel: approximate side of each panel, pixels (grids are scaled up by an integer).

    Returns:
        (H', W', 3) uint8 display image (+x up, +y left).
    """
    import numpy as np

    from coopmap.viz import bev_to_rgb, draw_boxes, hstack_images, seg_to_rgb, to_display

    if detection.bev is None:
        raise ModelError("the detection has no BEV image (build the Detector with keep_bev=True)")
    bev = bev_to_rgb(detection.bev)
    k = max(1, round(panel / bev.shape[0]))
    bev = np.repeat(np.repeat(bev, k, axis=0), k, axis=1)
    seg = seg_to_rgb(np.asarray(detection.class_map))
    ks = max(1, round(bev.shape[0] / seg.shape[0]))
    seg = np.repeat(np.repeat(seg, ks, axis=0), ks, axis=1)
    left = to_display(draw_boxes(bev, detection.boxes, geometry))
    right = to_display(draw_boxes(seg, detection.boxes, geometry, color=(255, 255, 255)))
    n = len(detection.boxes)
    top = hstack_images(
        [left, right],
        titles=[
            f"BEV + {n} boxes (x up, y left)",
            f"segmentation {seg.shape[0] // ks}x{seg.shape[1] // ks}",
        ],
    )
    return np.concatenate([top, _legend(top.shape[1])], axis=0)


def detect_scans(
    scans: Iterable[tuple[str, np.ndarray]],
    detector: Any,
    out: Path,
    pictures: bool = True,
    progress: bool = True,
    failures: list[tuple[str, str]] | None = None,
) -> list[tuple[str, int, Detection]]:
    """Run ``detector`` on each ``(name, points)`` scan; write OUT/<name>.txt and .png.

    Returns ``(name, number of points, detection)`` per scan, in order. With a
    ``failures`` list, a scan the detector rejects (:class:`CoopmapError`) is appended
    as ``(name, reason)`` and the batch goes on; without one, the error is raised.
    """
    from tqdm import tqdm

    from coopmap.evaluate import write_detections
    from coopmap.viz import save_png

    out.mkdir(parents=True, exist_ok=True)
    results: list[tuple[str, int, Detection]] = []
    for name, points in tqdm(scans, desc="detect", unit="scan", disable=not progress):
        det = _attempt(name, detector, points, failures=failures)
        if det is None:
            continue
        write_detections(out / f"{name}.txt", det.boxes)
        if pictures:
            save_png(out / f"{name}.png", render_detection(det, detector.geometry))
        results.append((name, len(points), det))
    return results


def _floor_cell(det: Detection) -> str:
    """'0.76 m r+0.1 p-0.3 est.' : the floor the scan was levelled with, and its source."""
    import math

    f = det.floor
    tag = {"estimated": "fit", "smoothed": "smoothed", "fallback": "NO FLOOR: fixed"}.get(
        det.floor_source, det.floor_source
    )
    if det.floor_estimate is not None and det.floor_estimate.method == "support":
        tag = "support"
    return f"{f.height:.2f} m r{math.degrees(f.roll):+.1f} p{math.degrees(f.pitch):+.1f} {tag}"


def _write_floor_json(path: Path, results: list[tuple[str, int, Detection]]) -> None:
    """OUT/detect.json: per scan its points, boxes and the floor it was levelled with."""
    import json

    doc = {
        "frame": "levelled (floor at the BEV min_z, x/y the sensor's projected on the floor)",
        "scans": [
            {"scan": name, "points": n, "boxes": len(det.boxes), "floor": det.floor_report()}
            for name, n, det in results
        ],
    }
    path.write_text(json.dumps(doc, indent=1) + "\n")


def _summary_table(results: list[tuple[str, int, Detection]]) -> Any:
    from collections import Counter

    from rich.table import Table

    from coopmap.classes import CLASS_NAMES

    table = Table(title="coopmap detect")
    for col in (
        "scan",
        "points",
        "floor (height, roll, pitch deg)",
        "boxes",
        "classes (count, best score)",
        "ms",
    ):
        table.add_column(col, justify="left" if col[0] in "sfc" else "right")
    for name, n_points, det in results:
        counts = Counter(int(c) for c in det.boxes.cls)
        best = {c: float(det.boxes.score[det.boxes.cls == c].max()) for c in counts}
        classes = ", ".join(
            f"{CLASS_NAMES[c]} x{k} ({best[c]:.2f})" for c, k in sorted(counts.items())
        )
        ms = 1000.0 * sum(det.timings.values())
        table.add_row(
            name,
            str(n_points),
            _floor_cell(det),
            str(len(det.boxes)),
            classes or "-",
            f"{ms:.0f}",
        )
    return table


def detector_config(
    weights: Path | None,
    device: str,
    score_threshold: float,
    backend: str,
    ground: str,
    sensor_height: float | None,
    tilt_deg: tuple[float, float] | None,
    floor_smoothing: float = 0.0,
) -> DetectorConfig:
    """The :class:`~coopmap.detect.DetectorConfig` of the detect options (degrees -> rad).

    Raises:
        ConfigError: ``ground`` or another option is invalid.
    """
    import math

    from coopmap.detect import DetectorConfig
    from coopmap.errors import ConfigError

    if ground not in ("auto", "fixed", "lowest"):
        raise ConfigError(f"--ground must be auto, fixed or lowest, got {ground!r}")
    if tilt_deg is not None and not all(math.isfinite(v) and abs(v) <= 45 for v in tilt_deg):
        raise ConfigError(f"--tilt-deg must be two angles within +-45 degrees, got {tilt_deg}")
    return DetectorConfig(
        weights=weights,
        device=device,
        score_threshold=score_threshold,
        backend="onnx" if backend == "onnx" else "torch",
        ground=ground,  # type: ignore[arg-type]
        sensor_height=sensor_height,
        tilt=None if tilt_deg is None else (math.radians(tilt_deg[0]), math.radians(tilt_deg[1])),
        floor_smoothing=floor_smoothing,
    )


# --------------------------------------------------------------------------- command
# the options (declarations: flag, bounds, help)
ScanOrDir = Annotated[
    Path | None,
    typer.Argument(help="A .bin, .pcd or .npy scan, or a folder of them (or use --bag)."),
]
Out = Annotated[Path, typer.Option("--out", help="Output folder for <stem>.txt and <stem>.png.")]
Ground = Annotated[
    str,
    typer.Option(
        "--ground",
        help="Floor under the sensor: auto (fit the floor plane per scan, fall back to the "
        "fixed pose), fixed (--sensor-height / --tilt-deg) or lowest (the lowest point).",
    ),
]
SensorHeight = Annotated[
    float | None,
    typer.Option(
        "--sensor-height",
        min=0.01,
        max=20.0,
        help="Sensor height above the floor, m, for --ground fixed and the auto fallback "
        "(default 0.5, the simulator's).",
    ),
]
TiltDeg = Annotated[
    tuple[float, float] | None,
    typer.Option(
        "--tilt-deg",
        help="ROLL PITCH of the sensor over the floor, degrees, for --ground fixed and the "
        "auto fallback (default level).",
    ),
]
Backend = Annotated[str, typer.Option("--backend", help="torch or onnx (onnxruntime).")]
Pictures = Annotated[bool, typer.Option("--png/--no-png", help="Write a PNG per scan.")]
Bag = Annotated[
    Path | None,
    typer.Option("--bag", help="A rosbag2 bag (sqlite3 or MCAP): detect on its PointCloud2 topic."),
]
Topic = Annotated[
    str | None,
    typer.Option("--topic", help="The bag's PointCloud2 topic (default: its only one)."),
]


def detect(
    out: Out,
    scan_or_dir: ScanOrDir = None,
    weights: Weights = None,
    ground: Ground = "auto",
    sensor_height: SensorHeight = None,
    tilt_deg: TiltDeg = None,
    score_threshold: ScoreThreshold = SCORE_THRESHOLD,
    device: Device = "cpu",
    backend: Backend = "torch",
    pictures: Pictures = True,
    bag: Bag = None,
    topic: Topic = None,
) -> None:
    """Detect and segment movable objects in LiDAR scans with the trained network."""
    from coopmap.detect import Detector

    files = _check_inputs(scan_or_dir, bag, weights, backend)
    config = detector_config(
        weights, device, score_threshold, backend, ground, sensor_height, tilt_deg,
        floor_smoothing=0.8 if bag is not None else 0.0,  # a bag is a stream
    )  # fmt: skip
    detector = Detector(config=config)
    failures: list[tuple[str, str]] = []  # the batch goes on past a bad scan
    if bag is not None:
        from coopmap.ros.bag import bag_scans

        scans: Iterable[tuple[str, np.ndarray]] = bag_scans(bag, topic)
    else:
        scans = file_scans(files, failures)
    results = detect_scans(scans, detector, out, pictures=pictures, failures=failures)
    _write_floor_json(out / "detect.json", results)
    _report(results, failures, out, pictures)


def _check_inputs(
    scan_or_dir: Path | None, bag: Path | None, weights: Path | None, backend: str
) -> list[Path]:
    """The scan files to read (none for ``--bag``), after checking the options.

    Raises:
        PointCloudError: neither or both of SCAN_OR_DIR and ``--bag``, or no scans there.
        ModelError: ``--weights`` is no readable file, or ``--backend`` is unknown.
    """
    from coopmap.errors import PointCloudError

    if (scan_or_dir is None) == (bag is None):
        raise PointCloudError("give either SCAN_OR_DIR or --bag BAG (one of them)")
    files = scan_files(scan_or_dir) if scan_or_dir is not None else []
    check_weights(weights)
    check_backend(backend, "--backend")
    return files


def _report(
    results: list[tuple[str, int, Detection]],
    failures: list[tuple[str, str]],
    out: Path,
    pictures: bool,
) -> None:
    """Print the summary table and what was written; list the scans that failed.

    Raises:
        PointCloudError: some scans failed (the others were written).
    """
    from rich.console import Console

    from coopmap.errors import PointCloudError

    console = Console()
    console.print(_summary_table(results))
    console.print(
        f"wrote {len(results)} detection files{' and pictures' if pictures else ''} to {out}/"
    )
    if failures:
        for name, reason in failures:
            console.print(f"[red]failed[/] {name}: {reason}", highlight=False)
        raise PointCloudError(
            f"{len(failures)} of {len(failures) + len(results)} scans failed (listed above); "
            f"first: {failures[0][0]}: {failures[0][1]}"
        )


def register(app: typer.Typer) -> None:
    """Add ``coopmap detect`` to ``app``."""
    app.command("detect", help=reflow(detect.__doc__), epilog=reflow(EPILOG))(detect)
