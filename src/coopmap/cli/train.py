"""``coopmap train``: train the multi-task network on a generated dataset."""

from __future__ import annotations

import os
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer

from coopmap.cli.options import reflow

if TYPE_CHECKING:
    from coopmap.train import TrainConfig, TrainSummary

__all__ = ["register"]

EPILOG = """Examples:

  coopmap train --data data --preset fast --epochs 40 --out runs/fast --config cpu_small

  coopmap train --data data --out runs/fast --resume --epochs 60    # continue a run

  coopmap train --data data --out runs/fast --config cpu_small --time-budget 90

  torchrun --nproc-per-node 4 -m coopmap train --data data --preset paper --epochs 300 --out runs/paper

DATA holds train/ and val/ (from `coopmap generate`). RUN_DIR receives config.yaml (the
resolved configuration), log.csv (every loss term, lr, samples/s per logged step, and the
validation losses), tb/ (TensorBoard), last.pt (for --resume) and best.pt (lowest
validation loss; loadable by `coopmap evaluate --weights` and `coopmap detect`).
"""

# --- the options (declarations: flag, bounds, help) ---------------------------------------
Data = Annotated[Path, typer.Option("--data", help="Dataset root holding train/ and val/.")]
Out = Annotated[Path, typer.Option("--out", help="Run directory (created).")]
Preset = Annotated[
    str | None,
    typer.Option("--preset", help="Model preset: fast or paper (default: the config's)."),
]
Epochs = Annotated[
    int | None, typer.Option("--epochs", min=1, help="Epochs E of the cosine schedule.")
]
ConfigFile = Annotated[
    Path | None,
    typer.Option(
        "--config",
        help="Training YAML or preset name (default: the default preset; on --resume "
        "RUN_DIR/config.yaml).",
    ),
]
Resume = Annotated[bool, typer.Option("--resume", help="Continue from RUN_DIR/last.pt.")]
MaxSamples = Annotated[
    int | None,
    typer.Option("--max-samples", min=1, help="Use only the first M training samples."),
]
Workers = Annotated[
    int | None, typer.Option("--workers", min=0, help="DataLoader worker processes.")
]
Device = Annotated[str | None, typer.Option("--device", help="auto, cpu or cuda.")]
TimeBudget = Annotated[
    float | None,
    typer.Option(
        "--time-budget",
        min=0.01,
        help="Stop cleanly after this many minutes (saving last.pt and best.pt).",
    ),
]
MaxIterations = Annotated[
    int | None,
    typer.Option("--max-iterations", min=1, help="Stop after this many forward/backward passes."),
]
BatchSize = Annotated[
    int | None,
    typer.Option("--batch-size", min=1, help="Samples per forward pass (per GPU)."),
]
EffectiveBatch = Annotated[
    int | None,
    typer.Option(
        "--effective-batch", min=1, help="Samples per optimizer step (by gradient accumulation)."
    ),
]
Seed = Annotated[
    int | None, typer.Option("--seed", help="Seed of the model init, shuffling and augmentation.")
]
ValEvery = Annotated[
    int | None,
    typer.Option("--val-every", min=1, help="Validation loss (and best.pt) every K epochs."),
]
Threads = Annotated[
    int | None,
    typer.Option("--threads", min=1, help="torch CPU threads of the training process."),
]


def train(
    data: Data,
    out: Out,
    preset: Preset = None,
    epochs: Epochs = None,
    config: ConfigFile = None,
    resume: Resume = False,
    max_samples: MaxSamples = None,
    workers: Workers = None,
    device: Device = None,
    time_budget: TimeBudget = None,
    max_iterations: MaxIterations = None,
    batch_size: BatchSize = None,
    effective_batch: EffectiveBatch = None,
    seed: Seed = None,
    val_every: ValEvery = None,
    threads: Threads = None,
) -> None:
    """Train the detection + segmentation network (Adam, cosine lr, augmented points)."""
    from coopmap.train import train_model

    config = _check_run(data, out, device, config, resume)
    cfg = _train_config(
        config,
        top={
            "preset": preset,
            "epochs": epochs,
            "device": device,
            "time_budget_min": time_budget,
            "max_iterations": max_iterations,
            "seed": seed,
            "threads": threads,
            "val_every": val_every,
        },
        data={
            "workers": workers,
            "max_train_samples": max_samples,
            "batch_size": batch_size,
            "effective_batch": effective_batch,
        },
    )
    if cfg.threads:  # process-wide state: set by the entry point, not by the trainer
        import torch

        torch.set_num_threads(cfg.threads)
    summary = train_model(cfg, data, out, resume=resume)
    if int(os.environ.get("RANK", "0")) == 0:  # under torchrun only rank 0 reports
        _print_summary(out, cfg, summary)


def _check_run(
    data: Path, out: Path, device: str | None, config: Path | None, resume: bool
) -> Path | None:
    """Check the data folder, ``--device`` and ``--resume``; the config to start from
    (``--config``, or on ``--resume`` RUN_DIR/config.yaml; None: the default preset).

    Raises:
        DatasetError: DATA is no folder or has no train/ split.
        ConfigError: an unknown device, or ``--resume`` without RUN_DIR/last.pt.
    """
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
    return config


def _train_config(config: Path | None, top: dict[str, Any], data: dict[str, Any]) -> TrainConfig:
    """The training configuration: ``config`` (None: the default preset) with the given
    options over it (``top``: TrainConfig fields, ``data``: its ``data`` section; None
    values are options not given).

    Raises:
        ConfigError: the file is invalid, or an option is out of its field's range.
    """
    from coopmap.config import config_from_dict
    from coopmap.train import TrainConfig, load_train_config

    merged = load_train_config(config if config is not None else "default").model_dump()
    merged.update({k: v for k, v in top.items() if v is not None})
    merged["data"].update({k: v for k, v in data.items() if v is not None})
    return config_from_dict(TrainConfig, merged, source="command-line options")


def _print_summary(out: Path, cfg: TrainConfig, summary: TrainSummary) -> None:
    """The run's table: preset, device, epochs, steps, throughput, stop reason, losses."""
    from rich.console import Console
    from rich.table import Table

    def fmt(v: float | None) -> str:
        return "-" if v is None else f"{v:.4f}"

    table = Table(title=f"coopmap train: {out}")
    table.add_column("item")
    table.add_column("value", justify="right")
    accumulated = f"{summary.effective_batch} ({summary.accumulation_steps} accumulated)"
    rows = [
        ("preset", cfg.preset),
        ("device", summary.device),
        ("epochs done / E", f"{summary.epochs_done} / {cfg.epochs}"),
        ("iterations (forward/backward)", str(summary.iterations)),
        ("optimizer steps", str(summary.steps)),
        ("effective batch", accumulated),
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
    """Add ``coopmap train`` to ``app``."""
    app.command("train", help=reflow(train.__doc__), epilog=reflow(EPILOG))(train)
