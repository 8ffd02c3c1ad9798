"""What a training run writes besides checkpoints: the run folder, ``log.csv``,
TensorBoard events, loss means over a logging window, the progress bar.

Only rank 0 writes; the other ranks get ``None`` / a :class:`NullWriter`.
"""

from __future__ import annotations

import csv
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch

from coopmap.train.distributed import DistInfo, sum_over_ranks

__all__ = [
    "CsvLog",
    "Meter",
    "NullWriter",
    "RunPaths",
    "last_train_total",
    "peak_mem_mb",
    "progress_bar",
    "show_losses",
    "tensorboard_writer",
]


@dataclass(frozen=True)
class RunPaths:
    """Files of a run directory."""

    root: Path

    @property
    def last(self) -> Path:
        """``last.pt``: weights plus the resume state."""
        return self.root / "last.pt"

    @property
    def best(self) -> Path:
        """``best.pt``: the weights of the lowest validation loss."""
        return self.root / "best.pt"

    @property
    def log(self) -> Path:
        """``log.csv``: one row per logging window and per validation."""
        return self.root / "log.csv"

    @property
    def config(self) -> Path:
        """``config.yaml``: the resolved configuration."""
        return self.root / "config.yaml"

    @property
    def tensorboard(self) -> Path:
        """``tb/``: TensorBoard events."""
        return self.root / "tb"


class NullWriter:
    """Stands in for a TensorBoard writer when it is off or cannot be imported."""

    def add_scalar(self, *args: Any, **kwargs: Any) -> None:
        pass

    def flush(self) -> None:
        pass

    def close(self) -> None:
        pass


def tensorboard_writer(enabled: bool, path: Path) -> Any:
    """A ``SummaryWriter`` on ``path``, or a :class:`NullWriter` (off, or tensorboard missing)."""
    if not enabled:
        return NullWriter()
    try:
        from torch.utils.tensorboard import SummaryWriter
    except Exception:  # tensorboard missing or broken: logging to CSV only
        return NullWriter()
    return SummaryWriter(str(path))


class CsvLog:
    """Append-only CSV: fixed leading columns, then every loss term (fixed at the first row)."""

    LEAD = ("phase", "epoch", "iteration", "step", "lr", "samples_per_s", "wall_s", "peak_mem_mb")

    def __init__(self, path: Path) -> None:
        self.path = path
        self.columns: list[str] | None = None
        if path.is_file() and path.stat().st_size:
            with path.open() as f:
                self.columns = next(csv.reader(f), None)

    def write(self, row: dict[str, Any]) -> None:
        """Append ``row`` (missing columns empty; the header is written with the first row)."""
        if self.columns is None:
            losses = sorted(k for k in row if k not in self.LEAD)
            losses = (["total"] if "total" in losses else []) + [k for k in losses if k != "total"]
            self.columns = [*self.LEAD, *losses]
            with self.path.open("w", newline="") as f:
                csv.writer(f).writerow(self.columns)
        with self.path.open("a", newline="") as f:
            csv.writer(f).writerow([_fmt(row.get(c, "")) for c in self.columns])


def _fmt(v: Any) -> Any:
    return f"{v:.6g}" if isinstance(v, float) else v


def last_train_total(path: Path) -> float | None:
    """The last logged training total loss in ``log.csv`` at ``path`` (None: none yet)."""
    if not path.is_file():
        return None
    with path.open() as f:
        rows = [r for r in csv.DictReader(f) if r.get("phase") == "train" and r.get("total")]
    return float(rows[-1]["total"]) if rows else None


class Meter:
    """Sums of named losses weighted by sample count."""

    def __init__(self) -> None:
        self.sums: dict[str, float] = {}
        self.count = 0

    def add(self, losses: dict[str, float], n: int) -> None:
        """Add one batch's mean ``losses`` over ``n`` samples."""
        for k, v in losses.items():
            self.sums[k] = self.sums.get(k, 0.0) + v * n
        self.count += n

    def mean(self, dist_info: DistInfo | None = None) -> dict[str, float]:
        """Sample-weighted means (over all ranks when ``dist_info`` is distributed)."""
        keys = sorted(self.sums)
        vals = torch.tensor([self.sums[k] for k in keys] + [float(self.count)], dtype=torch.float64)
        vals = sum_over_ranks(vals, dist_info)
        n = max(vals[-1].item(), 1.0)
        return {k: vals[i].item() / n for i, k in enumerate(keys)}


def peak_mem_mb(device: torch.device) -> float:
    """Peak GPU memory allocated by torch (CUDA) or peak resident memory of this process (CPU)."""
    if device.type == "cuda":
        return torch.cuda.max_memory_allocated(device) / 2**20
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # Linux: KiB


def progress_bar(loader: Iterable[Any], epoch: int, epochs: int, enabled: bool) -> Any:
    """A tqdm bar over ``loader`` labelled ``epoch e/E`` (disabled off rank 0)."""
    from tqdm.auto import tqdm

    desc = f"epoch {epoch + 1}/{epochs}"
    return tqdm(loader, desc=desc, disable=not enabled, leave=False, dynamic_ncols=True)


def show_losses(bar: Any, losses: dict[str, torch.Tensor], lr: float) -> None:
    """Put the total loss and the learning rate on the bar."""
    bar.set_postfix(loss=f"{float(losses['total'].detach()):.3f}", lr=f"{lr:.2e}", refresh=False)
