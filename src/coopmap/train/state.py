"""The checkpoint state of a training run: progress, RNG states, ``last.pt`` / ``best.pt``.

Both files are written by :func:`coopmap.model.save_checkpoint` (model + meta). The meta
holds the preset, the resolved train config, the epoch, the last validation loss and the
optimizer step; ``last.pt`` adds ``meta["resume"]``: the :class:`Progress` fields, the
optimizer and scheduler state dicts and the RNG states (plain values and tensors, so the
file loads with ``weights_only``). This format is what ``--resume`` reads; keep it.
"""

from __future__ import annotations

import random
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import torch

from coopmap.errors import ConfigError

if TYPE_CHECKING:
    from coopmap.model import CoopNet

__all__ = [
    "Progress",
    "ResumeState",
    "read_resume_state",
    "rng_state",
    "run_meta",
    "seed_everything",
    "set_rng_state",
    "write_checkpoint",
]


@dataclass
class Progress:
    """Where a run stands; saved in ``last.pt`` and restored by ``--resume``.

    ``epoch`` is the epoch in progress (0-based) and ``batches_done`` its micro-batches
    already trained; ``iteration`` counts micro-batches (forward/backward passes) and
    ``step`` optimizer steps over the whole run.
    """

    epoch: int = 0
    batches_done: int = 0
    iteration: int = 0
    step: int = 0
    best_loss: float | None = None
    best_epoch: int | None = None
    last_val: float | None = None


def seed_everything(seed: int) -> None:
    """Seed Python's, numpy's global and torch's RNGs."""
    random.seed(seed)
    np.random.seed(seed % 2**32)  # noqa: NPY002 (the global RNG other code may use)
    torch.manual_seed(seed)


def rng_state() -> dict[str, Any]:
    """RNG states as plain values and tensors (the checkpoint loads with weights_only)."""
    np_state = np.random.get_state(legacy=False)  # noqa: NPY002 (the global RNG other code may use)
    np_state["state"]["key"] = np_state["state"]["key"].tolist()
    state: dict[str, Any] = {
        "python": random.getstate(),
        "numpy": np_state,
        "torch": torch.get_rng_state(),
    }
    if torch.cuda.is_available():
        state["cuda"] = torch.cuda.get_rng_state_all()
    return state


def set_rng_state(state: dict[str, Any]) -> None:
    """Restore what :func:`rng_state` returned (CUDA states only where CUDA is available)."""
    py = state["python"]
    random.setstate((py[0], tuple(py[1]), py[2]))
    np_state = dict(state["numpy"])
    np_state["state"] = {
        **np_state["state"],
        "key": np.asarray(np_state["state"]["key"], np.uint32),
    }
    np.random.set_state(np_state)  # noqa: NPY002 (the global RNG other code may use)
    torch.set_rng_state(state["torch"])
    if "cuda" in state and torch.cuda.is_available():
        torch.cuda.set_rng_state_all(state["cuda"])


def run_meta(
    preset: str,
    train_config: dict[str, Any],
    epoch_done: int,
    progress: Progress,
    resume: tuple[torch.optim.Optimizer, Any] | None = None,
) -> dict[str, Any]:
    """The checkpoint meta of a run; with ``resume=(optimizer, scheduler)`` that of last.pt."""
    meta: dict[str, Any] = {
        "preset": preset,
        "train_config": train_config,
        "epoch": epoch_done,
        "val_loss": progress.last_val,
        "step": progress.step,
    }
    if resume is not None:
        optimizer, scheduler = resume
        meta["resume"] = {
            **asdict(progress),
            "optimizer": optimizer.state_dict(),
            "scheduler": scheduler.state_dict(),
            "rng": rng_state(),
        }
    return meta


def write_checkpoint(path: Path, model: CoopNet, meta: dict[str, Any]) -> None:
    """Write ``model`` + ``meta`` to ``path`` atomically (a ``.tmp`` file, then a rename)."""
    from coopmap.model import save_checkpoint

    tmp = path.with_suffix(".tmp")
    save_checkpoint(tmp, model, **meta)
    tmp.replace(path)


@dataclass
class ResumeState:
    """What ``last.pt`` holds for ``--resume``."""

    state_dict: dict[str, Any]
    optimizer: dict[str, Any]
    scheduler: dict[str, Any]
    rng: dict[str, Any]
    progress: Progress


def read_resume_state(path: Path) -> ResumeState:
    """Read the resume state of ``last.pt`` at ``path``.

    Raises:
        ConfigError: the file is not a coopmap training checkpoint (no ``meta["resume"]``).
    """
    from coopmap.model.checkpoint import read_checkpoint

    ckpt = read_checkpoint(path)
    if ckpt is None or "resume" not in ckpt.get("meta", {}):
        raise ConfigError(f"--resume: {path} is not a coopmap training checkpoint")
    state = ckpt["meta"]["resume"]
    return ResumeState(
        state_dict=ckpt["state_dict"],
        optimizer=state["optimizer"],
        scheduler=state["scheduler"],
        rng=state["rng"],
        progress=Progress(**{f.name: state[f.name] for f in fields(Progress)}),
    )
