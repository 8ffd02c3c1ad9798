"""Processes and devices of a training run: one CPU process, or DDP under torchrun.

:func:`setup_distributed` joins the process group when torchrun launched the process
(NCCL on CUDA, gloo on CPU) and says where this process runs (:class:`DistInfo`);
:func:`sum_over_ranks` and :func:`any_rank` are the two collective operations the loop
needs (loss means over all ranks, a stop decision every rank agrees on).
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field

import torch
import torch.distributed as dist

from coopmap.errors import ConfigError

__all__ = [
    "DistInfo",
    "any_rank",
    "cleanup_distributed",
    "pick_device",
    "setup_distributed",
    "sum_over_ranks",
]


@dataclass(frozen=True)
class DistInfo:
    """Where this process runs: rank among ``world_size``, its device."""

    rank: int = 0
    local_rank: int = 0
    world_size: int = 1
    device: torch.device = field(default_factory=lambda: torch.device("cpu"))

    @property
    def is_main(self) -> bool:
        """Rank 0: the process that writes the run directory."""
        return self.rank == 0

    @property
    def distributed(self) -> bool:
        """A process group is up (launched by torchrun)."""
        return dist.is_available() and dist.is_initialized()


def pick_device(pref: str, local_rank: int) -> torch.device:
    """``"cuda"``, ``"cpu"`` or ``"auto"`` (CUDA when available) -> this process's device.

    Raises:
        ConfigError: CUDA was asked for but is not available.
    """
    if pref == "cuda" or (pref == "auto" and torch.cuda.is_available()):
        if not torch.cuda.is_available():
            raise ConfigError("device 'cuda' requested but torch.cuda.is_available() is False")
        torch.cuda.set_device(local_rank)
        return torch.device("cuda", local_rank)
    return torch.device("cpu")


def setup_distributed(device: str = "auto") -> DistInfo:
    """Join the process group when launched by torchrun (RANK / WORLD_SIZE in the environment).

    NCCL on CUDA, gloo on CPU; ``init_method="env://"`` (MASTER_ADDR / MASTER_PORT), so
    several nodes work as torchrun sets them up. Without torchrun: one process, no group.
    """
    local_rank = int(os.environ.get("LOCAL_RANK", 0))
    dev = pick_device(device, local_rank)
    if "RANK" not in os.environ or "WORLD_SIZE" not in os.environ:
        return DistInfo(device=dev)
    if not dist.is_initialized():
        backend = "nccl" if dev.type == "cuda" else "gloo"
        dist.init_process_group(backend=backend, init_method="env://")
    return DistInfo(dist.get_rank(), local_rank, dist.get_world_size(), dev)


def cleanup_distributed() -> None:
    """Leave the process group, if one is up."""
    if dist.is_available() and dist.is_initialized():
        dist.destroy_process_group()


def sum_over_ranks(values: torch.Tensor, info: DistInfo | None) -> torch.Tensor:
    """``values`` (any shape, on the CPU) summed over all ranks; unchanged without a group."""
    if info is None or not info.distributed:
        return values
    values = values.to(info.device)
    dist.all_reduce(values)
    return values.cpu()


def any_rank(flag: bool, info: DistInfo) -> bool:
    """True on every rank when ``flag`` is True on at least one (a common stop decision)."""
    if not info.distributed:
        return flag
    t = torch.tensor([float(flag)], device=info.device)
    dist.all_reduce(t, op=dist.ReduceOp.MAX)
    return bool(t.item())
