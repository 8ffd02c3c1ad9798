"""``coopmap evaluate``: score a model on a dataset split (the paper's Table 1 and more)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from coopmap.cli.options import Device, ScoreThreshold, Weights, check_weights, reflow
from coopmap.detect import SCORE_THRESHOLD

if TYPE_CHECKING:
    from coopmap.dataset import DatasetSplit
    from coopmap.evaluate import EvalResult

__all__ = ["register"]

EPILOG = """Examples:

  coopmap evaluate --data data/test --out runs/eval            # the shipped model

  coopmap evaluate --data data/test --weights runs/fast/best.pt --out runs/eval_best --max-samples 200

Writes OUT/metrics.json (AP per class and mAPs by the paper's and the standard protocol,
per-pixel precision / recall / IoU), OUT/report.md and OUT/report.html (the paper's
Table 1 layout with the paper's figures beside ours, class ids as in the label files)
and OUT/detections/NNNNNN.txt (class_id x y z w l h yaw score per line, sensor frame).
"""


GROUND_MODES: tuple[str, ...] = ("true", "auto", "fixed", "lowest")
"""``--ground``: ``true`` levels calibrated scans with their true mount; the others are
the detector's own ground modes (:class:`coopmap.detect.DetectorConfig`)."""

# --- the options (declarations: flag, bounds, help) ---------------------------------------
Data = Annotated[
    Path,
    typer.Option("--data", help="Split directory, e.g. DIR/test (coopmap or the authors' layout)."),
]
Out = Annotated[Path, typer.Option("--out", help="Output directory (created).")]
MaxSamples = Annotated[
    int | None, typer.Option("--max-samples", min=1, help="Evaluate only the first M samples.")
]
AllGt = Annotated[
    bool,
    typer.Option(
        "--all-gt", help="Also score ground-truth boxes whose centre lies outside the BEV region."
    ),
]
Ground = Annotated[
    str,
    typer.Option(
        "--ground",
        help="Floor handling: true (level calibrated scans with their true mount), auto "
        "(the detector estimates floor and tilt), fixed (nominal 0.5 m, level) or lowest.",
    ),
]


def evaluate(
    data: Data,
    out: Out,
    weights: Weights = None,
    max_samples: MaxSamples = None,
    score_threshold: ScoreThreshold = SCORE_THRESHOLD,
    device: Device = "cpu",
    all_gt: AllGt = False,
    ground: Ground = "true",
) -> None:
    """Run the detector on every sample of a split and score boxes and segmentation.

    Scans of a randomised split (calib/NNNNNN.txt: a raised or tilted sensor) are levelled
    with their true mount by default (--ground true); --ground auto hands the raw scans
    to the detector's floor estimation instead (the real-scan mode). Scans without calib
    files are the paper's mount (floor at z = -0.5 m in the sensor frame).
    """
    from coopmap.detect import Detector
    from coopmap.errors import DatasetError
    from coopmap.evaluate import evaluate_split

    if not data.is_dir():
        raise DatasetError(f"--data {data} is not a directory")
    check_weights(weights)
    split = _open_split(data, ground, max_samples)
    detector = Detector(
        weights=weights,
        device=device,
        score_threshold=score_threshold,
        ground="fixed" if ground == "true" else ground,  # type: ignore[arg-type]
    )
    result = evaluate_split(
        split,
        detector,
        max_samples=max_samples,
        detections_dir=out / "detections",
        gt_centre_in_region=not all_gt,
        true_floor=ground == "true",
        info={
            "ground": ground,
            "data": str(data),
            "weights": str(weights) if weights else "shipped model",
            "score_threshold": score_threshold,
            "device": device,
        },
    )
    result.write(out)
    _print_results(result, out)
    _fail_on_skipped(result, out)


def _open_split(data: Path, ground: str, max_samples: int | None) -> DatasetSplit:
    """The split at ``data``; with ``max_samples`` only the unlabelled scans among the
    first M are listed as skipped.

    Raises:
        DatasetError: ``data`` holds no samples, or ``ground`` is unknown.
    """
    from coopmap.dataset import DatasetSplit
    from coopmap.errors import DatasetError

    if ground not in GROUND_MODES:
        raise DatasetError(f"--ground {ground!r} is not one of {', '.join(GROUND_MODES)}")
    split = DatasetSplit(data)
    if len(split) == 0:
        raise DatasetError(f"{data} holds no samples (no label/*.txt)")
    if max_samples is not None:  # only the unlabelled scans among the first M count
        last = split.names()[min(max_samples, len(split)) - 1]
        split.unlabelled = [s for s in split.unlabelled if s <= last]
    return split


def _print_results(result: EvalResult, out: Path) -> None:
    """Table 1 beside the paper's, the mAPs of both protocols, the mean detector time."""
    from rich.console import Console

    from coopmap.evaluate import results_table

    console = Console()
    console.print(results_table(result))
    for proto in ("paper", "standard"):
        s = result.detection.summary(proto)
        console.print(
            f"{proto:>8}: mAP@0.5 {100 * s['map@0.5']:.1f} %  "
            f"mAP@0.1:0.9 {100 * s['map@0.1:0.9']:.1f} %  "
            f"mAP@0.5:0.95 {100 * s['map@0.5:0.95']:.1f} %"
        )
    ms = result.timings.get("total")
    if ms is not None:
        console.print(f"mean detector time {ms:.1f} ms per scan")
    console.print(
        f"wrote {out / 'metrics.json'}, {out / 'report.md'} (+ .html), {out / 'detections'}/"
    )


def _fail_on_skipped(result: EvalResult, out: Path) -> None:
    """List the skipped samples; the batch went on, so its exit code says it is incomplete.

    Raises:
        DatasetError: some samples were skipped (the scores cover the others).
    """
    from rich.console import Console

    from coopmap.errors import DatasetError

    skipped = result.info.get("skipped", [])
    if not skipped:
        return
    console = Console()
    for s in skipped:
        console.print(f"[yellow]skipped[/] {s['sample']}: {s['reason']}", highlight=False)
    raise DatasetError(
        f"{len(skipped)} of {len(skipped) + result.n_samples} samples skipped "
        f"(listed above and in {out / 'metrics.json'}); the scores cover the other "
        f"{result.n_samples}"
    )


def register(app: typer.Typer) -> None:
    """Add ``coopmap evaluate`` to ``app``."""
    app.command("evaluate", help=reflow(evaluate.__doc__), epilog=reflow(EPILOG))(evaluate)
