"""``coopmap train``: train the multi-task network on a generated dataset."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import typer

__all__ = ["register"]

EPILOG = """Examples:

  coopmap train --data data --preset fast --epochs 40 --out runs/fast --config configs/train/cpu_small.yaml

  coopmap train --data data --out runs/fast --resume --epochs 60          # continue a run

  coopmap train --data data --out runs/fast --config configs/train/cpu_small.yaml --time-budget 90

  torchrun --nproc-per-node 4 -m coopmap train --data data --preset paper --epochs 300 --out runs/paper

DATA holds train/ and val/ (from `coopmap generate`). RUN_DIR receives config.yaml (the
resolved configuration), log.csv (every loss term, lr, samples/s per logged step, and the
validation losses), tb/ (TensorBoard), last.pt (for --resume) and best.pt (lowest
validation loss; loadable by `coopmap evaluate --weights` and `coopmap detect`).
"""


def train(
    data: Path = typer.Option(..., "--data", help="Dataset root holding train/ and val/."),
    out: Path = typer.Option(..., "--out", help="Run directory (created)."),
    preset: str | None = typer.Option(
        None, "--preset", help="Model preset: fast or paper (default: the config's)."
    ),
    epochs: int | None = typer.Option(
        None, "--epochs", min=1, help="Epochs E of the cosine schedule."
    ),
    config: Path | None = typer.Option(
        None,
        "--config",
        help="Training YAML (default configs/train/default.yaml; on --resume RUN_DIR/config.yaml).",
    ),
    resume: bool = typer.Option(False, "--resume", help="Continue from RUN_DIR/last.pt."),
    max_samples: int | None = typer.Option(
        None, "--max-samples", min=1, help="Use only the first M training samples."
    ),
    workers: int | None = typer.Option(
        None, "--workers", min=0, help="DataLoader worker processes."
    ),
    device: str | None = typer.Option(None, "--device", help="auto, cpu or cuda."),
    time_budget: float | None = typer.Option(
        None,
        "--time-budget",
        min=0.01,
        help="Stop cleanly after this many minutes (saving last.pt and best.pt).",
    ),
    max_iterations: int | None = typer.Option(
        None, "--max-iterations", min=1, help="Stop after this many forward/backward passes."
    ),
    batch_size: int | None = typer.Option(
        None, "--batch-size", min=1, help="Samples per forward pass (per GPU)."
    ),
    effective_batch: int | None = typer.Option(
        None,
        "--effective-batch",
        min=1,
        help="Samples per optimizer step (by gradient accumulation).",
    ),
    seed: int | None = typer.Option(
        None, "--seed", help="Seed of the model init, shuffling and augmentation."
    ),
    val_every: int | None = typer.Option(
        None, "--val-every", min=1, help="Validation loss (and best.pt) every K epochs."
    ),
    threads: int | None = typer.Option(
        None, "--threads", min=1, help="torch CPU threads of the training process."
    ),
) -> None:
    """Train the detection + segmentation network (Adam, cosine lr, augmented points)."""
    from coopmap.errors import ConfigError, DatasetError

    if not data.is_dir():
        raise DatasetError(f"--data {data} is not a directory")
    if not (data / "train").is_dir():
        raise DatasetError(
            f"--data {data} has no train/ split (run `coopmap generate --out {data}`)"
        )
    if device is not None and device not in ("auto", "cpu", "cuda"):
        raise ConfigError(f"--device must be auto, cpu or cuda, got {device!r}")
    if config is None:
        config = out / "config.yaml" if resume and (out / "config.yaml").is_file() else None
    if resume and not (out / "last.pt").is_file():
        raise ConfigError(f"--resume: {out / 'last.pt'} does not exist")

    from coopmap.config import config_from_dict
    from coopmap.train import TrainConfig, load_train_config, train_model

    cfg = load_train_config(config if config is not None else "default")
    data_over: dict[str, Any] = {
        k: v
        for k, v in {
            "workers": workers,
            "max_train_samples": max_samples,
            "batch_size": batch_size,
            "effective_batch": effective_batch,
        }.items()
        if v is not None
    }
    top: dict[str, Any] = {
        k: v
        for k, v in {
            "preset": preset,
            "epochs": epochs,
            "device": device,
            "time_budget_min": time_budget,
            "max_iterations": max_iterations,
            "seed": seed,
            "threads": threads,
            "val_every": val_every,
        }.items()
        if v is not None
    }
    merged = cfg.model_dump()
    merged.update(top)
    merged["data"].update(data_over)
    cfg = config_from_dict(TrainConfig, merged, source="command-line options")

    if cfg.threads:  # process-wide state: set by the entry point, not by the trainer
        import torch

        torch.set_num_threads(cfg.threads)
    summary = train_model(cfg, data, out, resume=resume)
    if int(os.environ.get("RANK", "0")) != 0:
        return  # under torchrun only rank 0 reports

    from rich.console import Console
    from rich.table import Table

    table = Table(title=f"coopmap train: {out}")
    table.add_column("item")
    table.add_column("value", justify="right")

    def fmt(v: float | None) -> str:
        return "-" if v is None else f"{v:.4f}"

    rows = [
        ("preset", cfg.preset),
        ("device", summary.device),
        ("epochs done / E", f"{summary.epochs_done} / {cfg.epochs}"),
        ("iterations (forward/backward)", str(summary.iterations)),
        ("optimizer steps", str(summary.steps)),
        (
            "effective batch",
            f"{summary.effective_batch} ({summary.accumulation_steps} accumulated)",
        ),
        ("samples/s (training)", f"{summary.samples_per_s:.2f}"),
        ("wall time", f"{summary.wall_s / 60:.1f} min"),
        ("stopped by", summary.stopped_by),
        ("last val loss", fmt(summary.last_val_loss)),
        ("best val loss (epoch)", f"{fmt(summary.best_val_loss)} ({summary.best_epoch})"),
        ("best checkpoint", str(summary.paths.best)),
    ]
    for k, v in rows:
        table.add_row(k, v)
    Console().print(table)


def register(app: typer.Typer) -> None:
    app.command("train", epilog=EPILOG)(train)
