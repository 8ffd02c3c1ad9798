"""``coopmap evaluate``: score a model on a dataset split (the paper's Table 1 and more)."""

from __future__ import annotations

from pathlib import Path

import typer

__all__ = ["register"]

EPILOG = """Examples:

  coopmap evaluate --data data/test --out runs/eval            # the shipped model

  coopmap evaluate --data data/test --weights runs/fast/best.pt --out runs/eval_best --max-samples 200

Writes OUT/metrics.json (AP per class and mAPs by the paper's and the standard protocol,
per-pixel precision / recall / IoU), OUT/report.md and OUT/report.html (the paper's
Table 1 layout with the paper's figures beside ours, class ids as in the label files)
and OUT/detections/NNNNNN.txt (class_id x y z w l h yaw score per line, sensor frame).
"""


def evaluate(
    data: Path = typer.Option(
        ..., "--data", help="Split directory, e.g. DIR/test (coopmap or the authors' layout)."
    ),
    out: Path = typer.Option(..., "--out", help="Output directory (created)."),
    weights: Path | None = typer.Option(
        None,
        "--weights",
        help="Model checkpoint; default: the shipped model (models/coopmap_fast.pt).",
    ),
    max_samples: int | None = typer.Option(
        None, "--max-samples", min=1, help="Evaluate only the first M samples."
    ),
    score_threshold: float = typer.Option(
        0.3,
        "--score-threshold",
        min=0.0,
        max=1.0,
        help="Detection confidence threshold (the paper's 0.3).",
    ),
    device: str = typer.Option("cpu", "--device", help="torch device, e.g. cpu or cuda."),
    all_gt: bool = typer.Option(
        False,
        "--all-gt",
        help="Also score ground-truth boxes whose centre lies outside the BEV region.",
    ),
    ground: str = typer.Option(
        "true",
        "--ground",
        help="Floor handling: true (level calibrated scans with their true mount), auto "
        "(the detector estimates floor and tilt), fixed (nominal 0.5 m, level) or lowest.",
    ),
) -> None:
    """Run the detector on every sample of a split and score boxes and segmentation.

    Scans of a randomised split (calib/NNNNNN.txt: a raised or tilted sensor) are levelled
    with their true mount by default (--ground true); --ground auto hands the raw scans
    to the detector's floor estimation instead (the real-scan mode). Scans without calib
    files are the paper's mount (floor at z = -0.5 m in the sensor frame).
    """
    from coopmap.errors import DatasetError, ModelError

    if not data.is_dir():
        raise DatasetError(f"--data {data} is not a directory")
    from coopmap.errors import file_problem

    if weights is not None and (problem := file_problem(weights)) is not None:
        raise ModelError(f"--weights {weights} {problem}")

    from rich.console import Console

    from coopmap.dataset import DatasetSplit
    from coopmap.detect import Detector
    from coopmap.evaluate import evaluate_split, results_table

    modes = ("true", "auto", "fixed", "lowest")
    if ground not in modes:
        raise DatasetError(f"--ground {ground!r} is not one of {', '.join(modes)}")
    split = DatasetSplit(data)
    if len(split) == 0:
        raise DatasetError(f"{data} holds no samples (no label/*.txt)")
    if max_samples is not None:  # only the unlabelled scans among the first M count
        last = split.names()[min(max_samples, len(split)) - 1]
        split.unlabelled = [s for s in split.unlabelled if s <= last]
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
    skipped = result.info.get("skipped", [])
    if skipped:  # the batch went on; its exit code says that it was incomplete
        for s in skipped:
            console.print(f"[yellow]skipped[/] {s['sample']}: {s['reason']}", highlight=False)
        raise DatasetError(
            f"{len(skipped)} of {len(skipped) + result.n_samples} samples skipped "
            f"(listed above and in {out / 'metrics.json'}); the scores cover the other "
            f"{result.n_samples}"
        )


def register(app: typer.Typer) -> None:
    """Add ``coopmap evaluate`` to ``app``."""
    app.command("evaluate", epilog=EPILOG)(evaluate)
