"""Training throughput on this CPU: samples/s of forward + backward + Adam, loader included.

Every variant is a real :class:`coopmap.train.Trainer` (the code path of ``coopmap train``:
the DataLoader with its workers, augmentation and BEV / target encoding in the workers,
bf16 autocast, gradient accumulation, clipping, Adam, the schedule) built from a training
YAML (default ``cpu_ship``, the shipped model's recipe) plus the variant's overrides, on
the same small generated split. The variants' rounds are interleaved (order rotated every
round) so that background load hits all of them alike; each round of a variant first
trains ``--warm`` micro-batches untimed (the loader's prefetch queue reaches its steady
state; torch.compile compiles in the first round), then times ``--iters`` micro-batches.

Printed: per variant the median samples/s over the rounds, the median over rounds of the
ratio to the first variant measured in the same round, the CPU time per sample of the
training process (all its threads) and of its loader workers (from /proc: what a sample
costs, which background load barely changes, unlike wall time), the first micro-batch's
total loss (same seed and data for every variant: equal losses = equal arithmetic, up to
bf16 rounding) and the load average. A second table times one validation pass without and with
``data.cache: memory`` (the cache keeps the encoded BEV image and targets of unaugmented
items).

    .venv/bin/coopmap generate --out /tmp/bt_data --num 240 --seed 5
    .venv/bin/python benchmarks/bench_train.py /tmp/bt_data                 # all variants
    .venv/bin/python benchmarks/bench_train.py /tmp/bt_data --variants baseline channels_last
    .venv/bin/python benchmarks/bench_train.py --list
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import torch
from rich.console import Console
from rich.table import Table

from coopmap.config import config_from_dict
from coopmap.train import TrainConfig, Trainer, load_train_config
from coopmap.train.distributed import setup_distributed

VARIANTS: dict[str, dict[str, Any]] = {
    "baseline": {},
    "fp32": {"amp_cpu": False},
    "channels_last": {"channels_last": True, "channels_last_cpu": True},
    "2 threads": {"threads": 2},
    "no worker": {"data.workers": 0},
    "2 threads, no worker": {"threads": 2, "data.workers": 0},
    "cl, no worker": {"channels_last": True, "channels_last_cpu": True, "data.workers": 0},
    "cl + batch 16": {"channels_last": True, "channels_last_cpu": True, "data.batch_size": 16},
    "batch 16": {"data.batch_size": 16},
    "compile": {"compile": True},
    "cl + compile": {"channels_last": True, "channels_last_cpu": True, "compile": True},
    "cl + 2 threads": {"channels_last": True, "channels_last_cpu": True, "threads": 2},
    "cl + compile + 2 threads": {
        "channels_last": True,
        "channels_last_cpu": True,
        "compile": True,
        "threads": 2,
    },
    # without bf16 (a CPU with neither AMX nor AVX512-BF16 emulates it, far slower)
    "fp32 + cl": {"amp_cpu": False, "channels_last": True, "channels_last_cpu": True},
    "fp32 + cl + 2 threads": {
        "amp_cpu": False,
        "channels_last": True,
        "channels_last_cpu": True,
        "threads": 2,
    },
    "fp32 + 2 threads": {"amp_cpu": False, "threads": 2},
    "fp32 + compile": {"amp_cpu": False, "compile": True},
}
"""Name -> dotted TrainConfig overrides applied on top of the base YAML."""

DEFAULT_VARIANTS = ("baseline", "channels_last", "cl + 2 threads", "cl, no worker", "cl + compile")


def _override(cfg: TrainConfig, changes: dict[str, Any]) -> TrainConfig:
    data = cfg.model_dump()
    for key, value in changes.items():
        node = data
        *parents, leaf = key.split(".")
        for p in parents:
            node = node[p]
        node[leaf] = value
    return config_from_dict(TrainConfig, data, source=f"bench variant {changes}")


class Run:
    """One variant: a set-up Trainer and an endless stream of its training batches."""

    def __init__(self, name: str, cfg: TrainConfig, data: Path, out: Path) -> None:
        self.name, self.cfg = name, cfg
        self.trainer = Trainer(cfg, data, out)
        self._threads()
        self.trainer.info = setup_distributed(cfg.device)
        self.trainer._t0 = time.perf_counter()
        self.trainer._setup()
        self.batches = self._stream()
        self.micro = 0
        self.first_loss: float | None = None
        self.samples_per_s: list[float] = []
        self.cpu_ms: list[float] = []  # training process, per sample
        self.worker_ms: list[float] = []  # loader workers, per sample
        self._it: Any = None
        self.first_round_s: float | None = None

    def _threads(self) -> None:
        torch.set_num_threads(self.cfg.threads or os.cpu_count() or 1)

    def _stream(self) -> Iterator[dict[str, Any]]:
        tr, epoch = self.trainer, 0
        while True:
            tr.train_sampler.set_epoch(epoch)
            self._it = iter(tr.train_loader)
            yield from self._it
            epoch += 1

    def _train(self, n: int) -> int:
        """Train n micro-batches (optimizer step every `accum`); returns the samples seen."""
        tr, seen = self.trainer, 0
        tr.net.train()
        for _ in range(n):
            batch = next(self.batches)
            losses = tr._forward_backward(batch, tr.accum, sync=True)
            if self.first_loss is None:
                self.first_loss = float(losses["total"].detach())
            self.micro += 1
            if self.micro % tr.accum == 0:
                tr._optimizer_step()
            seen += len(batch["bev"])
        return seen

    def round(self, warm: int, iters: int) -> float:
        """One timed round; returns samples/s."""
        self._threads()
        t0 = time.perf_counter()
        self._train(warm)
        if self.first_round_s is None:
            self.first_round_s = time.perf_counter() - t0
        t1, c1, w1 = time.perf_counter(), time.process_time(), self._worker_cpu_s()
        seen = self._train(iters)
        sps = seen / (time.perf_counter() - t1)
        self.samples_per_s.append(sps)
        self.cpu_ms.append(1e3 * (time.process_time() - c1) / seen)
        self.worker_ms.append(1e3 * (self._worker_cpu_s() - w1) / seen)
        return sps

    def _worker_cpu_s(self) -> float:
        """CPU seconds (user + system) of the current loader iterator's worker processes."""
        total = 0.0
        for w in getattr(self._it, "_workers", []):
            try:
                fields = Path(f"/proc/{w.pid}/stat").read_text().rsplit(")", 1)[1].split()
                total += (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
            except (OSError, IndexError, ValueError):
                pass
        return total

    def validation_s(self) -> float:
        """Seconds per sample of one validation pass (forward + losses)."""
        self._threads()
        tr = self.trainer
        assert tr.val_loader is not None
        n = len(tr.val_loader.dataset)  # type: ignore[arg-type]
        t = time.perf_counter()
        tr._validate()
        return (time.perf_counter() - t) / n


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("data", nargs="?", default="/tmp/bt_data", help="dataset root (train/, val/)")
    ap.add_argument("--config", default="cpu_ship", help="base training YAML or preset name")
    ap.add_argument("--variants", nargs="+", default=list(DEFAULT_VARIANTS))
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--warm", type=int, default=4, help="untimed micro-batches per round")
    ap.add_argument("--iters", type=int, default=8, help="timed micro-batches per round")
    ap.add_argument("--no-validation", action="store_true", help="skip the validation table")
    ap.add_argument("--list", action="store_true", help="print the variants and exit")
    args = ap.parse_args()
    if args.list:
        for name, changes in VARIANTS.items():
            print(f"{name!r}: {changes}")
        return
    unknown = [v for v in args.variants if v not in VARIANTS]
    if unknown:
        raise SystemExit(f"unknown variants {unknown}; see --list")

    base = load_train_config(args.config)
    base = _override(base, {"tensorboard": False, "log_every": 10**6})
    console = Console(width=140)
    load0 = os.getloadavg()
    with tempfile.TemporaryDirectory() as tmp:
        runs = [
            Run(v, _override(base, VARIANTS[v]), Path(args.data), Path(tmp) / f"v{i}")
            for i, v in enumerate(args.variants)
        ]
        ratios: dict[str, list[float]] = {r.name: [] for r in runs}
        for k in range(args.rounds):
            order = runs[k % len(runs) :] + runs[: k % len(runs)]
            got = {r.name: r.round(args.warm, args.iters) for r in order}
            for r in runs:
                ratios[r.name].append(got[r.name] / got[runs[0].name])
            console.print(
                f"round {k + 1}/{args.rounds} (load {os.getloadavg()[0]:.1f}): "
                + ", ".join(f"{n} {v:.2f}" for n, v in got.items())
            )
        val: list[tuple[str, float, float]] = []
        if not args.no_validation and runs[0].trainer.val_loader is not None:
            for cache in ("none", "memory"):
                cfg = _override(runs[0].cfg, {"data.cache": cache})
                r = Run(f"cache {cache}", cfg, Path(args.data), Path(tmp) / f"val_{cache}")
                first = r.validation_s()
                val.append((cache, first, r.validation_s()))
        load1 = os.getloadavg()

    b = base.data
    table = Table(
        title=f"training throughput, preset {base.preset}, base config {args.config} "
        f"(batch {b.batch_size}, effective {b.effective_batch}, {b.workers} worker(s), "
        f"threads {base.threads}, bf16 {base.amp_cpu}); {args.rounds} rounds x {args.iters} "
        f"micro-batches after {args.warm} warm; load average {load0[0]:.1f} -> {load1[0]:.1f} "
        f"on {os.cpu_count()} cores"
    )
    for col in ("variant", "overrides", "samples/s (median)", "min..max", "ratio to first",
                "CPU ms/sample", "ratio", "worker CPU ms/sample", "first loss",
                "first round s"):  # fmt: skip
        table.add_column(col, justify="left" if col in ("variant", "overrides") else "right")
    for r in runs:
        s = r.samples_per_s
        table.add_row(
            r.name,
            ", ".join(f"{k}={v}" for k, v in VARIANTS[r.name].items()) or "-",
            f"{statistics.median(s):.2f}",
            f"{min(s):.2f}..{max(s):.2f}",
            f"{statistics.median(ratios[r.name]):.2f}x",
            f"{statistics.median(r.cpu_ms):.0f}",
            f"{statistics.median(runs[0].cpu_ms) / statistics.median(r.cpu_ms):.2f}x",
            f"{statistics.median(r.worker_ms):.0f}" if r.cfg.data.workers else "-",
            f"{r.first_loss:.4f}",
            f"{r.first_round_s:.0f}",
        )
    console.print(table)
    if val:
        vt = Table(title="validation pass (unaugmented items), ms per sample")
        for col in ("data.cache", "first pass", "second pass"):
            vt.add_column(col, justify="right")
        for cache, first, second in val:
            vt.add_row(cache, f"{1e3 * first:.0f}", f"{1e3 * second:.0f}")
        console.print(vt)


if __name__ == "__main__":
    main()
