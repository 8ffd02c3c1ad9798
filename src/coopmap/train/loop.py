"""The training loop (DESIGN.md §2 "Training"), from one CPU process to DDP on several GPUs.

One run, in steps:

1. set up the process group when launched by torchrun (NCCL on CUDA, gloo on CPU);
2. seed everything; build the model, the loss, Adam (lr 1e-3) and the cosine schedule
   ``factor(e) = ((1 + cos(pi e / E)) / 2) * 0.9 + 0.1``;
3. optionally resume model, optimizer, schedule, epoch and RNG state from ``last.pt``;
4. per epoch: forward / backward micro-batches (bf16 autocast and channels_last on CUDA),
   accumulate gradients to the effective batch, step; every K epochs the validation loss;
   keep ``best.pt`` (lowest validation total) and ``last.pt``;
5. stop at the last epoch, after ``max_iterations`` passes, or when the time budget runs
   out (then validate and save first); Ctrl-C saves last.pt.

Rank 0 alone writes ``log.csv``, TensorBoard events, ``config.yaml`` and checkpoints.
"""

from __future__ import annotations

import contextlib
import csv
import math
import os
import random
import time
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np
import torch
import torch.distributed as dist
import yaml
from torch.utils.data import DataLoader

from coopmap.errors import ConfigError, DatasetError
from coopmap.train.config import TrainConfig
from coopmap.train.data import BEVTrainingSet, EpochSampler, collate_batch

__all__ = [
    "CosineSchedule",
    "DistInfo",
    "Progress",
    "RunPaths",
    "TrainSummary",
    "Trainer",
    "lr_factor",
    "setup_distributed",
    "train_model",
]


def lr_factor(epoch: float, total_epochs: float, min_factor: float = 0.1) -> float:
    """The paper's cosine decay: ``((1 + cos(pi e / E)) / 2) * (1 - f) + f`` (e clipped to E)."""
    e = min(max(epoch, 0.0), total_epochs)
    return ((1.0 + math.cos(math.pi * e / total_epochs)) / 2.0) * (1.0 - min_factor) + min_factor


class CosineSchedule:
    """``LambdaLR`` callable over optimizer steps; its attributes go into the checkpoint.

    ``per_iteration``: the factor at the fractional epoch ``step / steps_per_epoch``;
    otherwise at the integer epoch ``step // steps_per_epoch``.
    """

    def __init__(
        self, total_epochs: float, steps_per_epoch: int, min_factor: float, per_iteration: bool
    ) -> None:
        self.total_epochs = float(total_epochs)
        self.steps_per_epoch = int(steps_per_epoch)
        self.min_factor = float(min_factor)
        self.per_iteration = bool(per_iteration)

    def epoch_of(self, step: int) -> float:
        e = step / self.steps_per_epoch
        return e if self.per_iteration else math.floor(e)

    def __call__(self, step: int) -> float:
        return lr_factor(self.epoch_of(step), self.total_epochs, self.min_factor)


# ---------------------------------------------------------------------------------------
# processes and devices


@dataclass(frozen=True)
class DistInfo:
    """Where this process runs: rank among ``world_size``, its device."""

    rank: int = 0
    local_rank: int = 0
    world_size: int = 1
    device: torch.device = field(default_factory=lambda: torch.device("cpu"))

    @property
    def is_main(self) -> bool:
        return self.rank == 0

    @property
    def distributed(self) -> bool:
        return dist.is_available() and dist.is_initialized()


def _pick_device(pref: str, local_rank: int) -> torch.device:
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
    dev = _pick_device(device, local_rank)
    if "RANK" not in os.environ or "WORLD_SIZE" not in os.environ:
        return DistInfo(device=dev)
    if not dist.is_initialized():
        backend = "nccl" if dev.type == "cuda" else "gloo"
        dist.init_process_group(backend=backend, init_method="env://")
    return DistInfo(dist.get_rank(), local_rank, dist.get_world_size(), dev)


def cleanup_distributed() -> None:
    if dist.is_available() and dist.is_initialized():
        dist.destroy_process_group()


def seed_everything(seed: int) -> None:
    random.seed(seed)
    np.random.seed(seed % 2**32)  # noqa: NPY002 (the global RNG other code may use)
    torch.manual_seed(seed)


def _rng_state() -> dict[str, Any]:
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


def _set_rng_state(state: dict[str, Any]) -> None:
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


# ---------------------------------------------------------------------------------------
# run directory and logs


@dataclass(frozen=True)
class RunPaths:
    """Files of a run directory."""

    root: Path

    @property
    def last(self) -> Path:
        return self.root / "last.pt"

    @property
    def best(self) -> Path:
        return self.root / "best.pt"

    @property
    def log(self) -> Path:
        return self.root / "log.csv"

    @property
    def config(self) -> Path:
        return self.root / "config.yaml"

    @property
    def tensorboard(self) -> Path:
        return self.root / "tb"


class _NullWriter:
    """Stands in for a TensorBoard writer when it is off or cannot be imported."""

    def add_scalar(self, *args: Any, **kwargs: Any) -> None:
        pass

    def flush(self) -> None:
        pass

    def close(self) -> None:
        pass


def _tensorboard_writer(enabled: bool, path: Path) -> Any:
    if not enabled:
        return _NullWriter()
    try:
        from torch.utils.tensorboard import SummaryWriter
    except Exception:  # tensorboard missing or broken: logging to CSV only
        return _NullWriter()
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


class _Meter:
    """Sums of named losses weighted by sample count."""

    def __init__(self) -> None:
        self.sums: dict[str, float] = {}
        self.count = 0

    def add(self, losses: dict[str, float], n: int) -> None:
        for k, v in losses.items():
            self.sums[k] = self.sums.get(k, 0.0) + v * n
        self.count += n

    def mean(self, dist_info: DistInfo | None = None) -> dict[str, float]:
        keys = sorted(self.sums)
        vals = torch.tensor([self.sums[k] for k in keys] + [float(self.count)], dtype=torch.float64)
        if dist_info is not None and dist_info.distributed:
            vals = vals.to(dist_info.device)
            dist.all_reduce(vals)
            vals = vals.cpu()
        n = max(vals[-1].item(), 1.0)
        return {k: vals[i].item() / n for i, k in enumerate(keys)}


# ---------------------------------------------------------------------------------------
# the trainer


@dataclass
class TrainSummary:
    """What a run did (also printed as a table by the CLI)."""

    epochs_done: int
    iterations: int
    steps: int
    best_epoch: int | None
    best_val_loss: float | None
    last_val_loss: float | None
    samples_per_s: float
    wall_s: float
    stopped_by: str
    accumulation_steps: int
    effective_batch: int
    device: str
    peak_mem_mb: float
    paths: RunPaths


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


def _to_device(obj: Any, device: torch.device) -> Any:
    if isinstance(obj, torch.Tensor):
        return obj.to(device, non_blocking=True)
    if isinstance(obj, dict):
        return {k: _to_device(v, device) for k, v in obj.items()}
    return obj


def _float_outputs(out: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
    """Model outputs cast to float32, so the losses are computed outside bf16."""
    return {k: v.float() for k, v in out.items()}


def _peak_mem_mb(device: torch.device) -> float:
    """Peak GPU memory allocated by torch (CUDA) or peak resident memory of this process (CPU)."""
    if device.type == "cuda":
        return torch.cuda.max_memory_allocated(device) / 2**20
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # Linux: KiB


class Trainer:
    """Trains one model preset on ``data_root/{train,val}`` into ``out_dir``.

    Args:
        cfg: the resolved configuration.
        data_root: dataset directory holding ``train/`` and (optionally) ``val/``.
        out_dir: run directory (created).
        resume: continue from ``out_dir/last.pt``.
        train_source / val_source: splits to use instead of reading ``data_root``
            (anything with ``__len__``, ``__getitem__`` -> Sample and ``geometry``).
    """

    def __init__(
        self,
        cfg: TrainConfig,
        data_root: str | Path | None,
        out_dir: str | Path,
        resume: bool = False,
        train_source: Any = None,
        val_source: Any = None,
    ) -> None:
        self.cfg = cfg
        self.data_root = Path(data_root) if data_root is not None else None
        self.paths = RunPaths(Path(out_dir))
        self.resume = resume
        self._train_source = train_source
        self._val_source = val_source
        self.progress = Progress()

    # the run, step by step --------------------------------------------------------------
    def fit(self) -> TrainSummary:
        """Run the training; returns what it did. Rank 0 writes the run directory."""
        if self.cfg.threads:
            torch.set_num_threads(self.cfg.threads)
        self.info = setup_distributed(self.cfg.device)
        try:
            self._t0 = time.perf_counter()
            self._setup()
            if self.resume:
                self._restore()
            self._write_config()
            stopped_by = self._run()
            return self._summary(stopped_by)
        finally:
            if hasattr(self, "writer"):
                self.writer.close()
            cleanup_distributed()

    def _run(self) -> str:
        """Epochs until the schedule's end, the iteration limit or the time budget."""
        cfg, p = self.cfg, self.progress
        start_epoch = p.epoch
        self.epochs_done = start_epoch
        for epoch in range(start_epoch, cfg.epochs):
            p.epoch = epoch
            t_epoch, batches_before = time.perf_counter(), p.batches_done
            try:
                stop = self._train_epoch(epoch)
            except KeyboardInterrupt:  # Ctrl-C: keep what was trained, resumable
                self._save(self.paths.last, self.epochs_done)
                return "interrupted"
            self.epochs_done = epoch + 1 if p.batches_done == self.batches_per_epoch else epoch
            if stop or self.epochs_done % cfg.val_every == 0 or self.epochs_done == cfg.epochs:
                self._validate_and_keep_best(self.epochs_done)
            if stop is None:
                share = (p.batches_done - batches_before) / self.batches_per_epoch
                self._epoch_s.append((time.perf_counter() - t_epoch) / max(share, 1e-9))
                self._fit_schedule_to_budget()
            self._save(self.paths.last, self.epochs_done)
            self.writer.flush()
            if stop:
                return stop
            p.batches_done = 0
        if not self.paths.best.is_file():  # nothing ran: keep the weights we have
            self._save(self.paths.best, self.epochs_done)
        return "epochs"

    def _train_epoch(self, epoch: int) -> str | None:
        """Train one epoch (or its rest after a resume); returns why it stopped early."""
        p, accum = self.progress, self.accum
        self.train_sampler.set_epoch(epoch)
        self.train_sampler.skip(p.batches_done * self.cfg.data.batch_size)
        self.net.train()
        self.optimizer.zero_grad(set_to_none=True)
        self._window = (_Meter(), time.perf_counter(), 0)
        bar = _progress_bar(self.train_loader, epoch, self.cfg.epochs, self.info.is_main)
        for batch in bar:
            # this micro-batch's accumulation group (the epoch's last group may be shorter)
            group_start = (p.batches_done // accum) * accum
            group_len = min(accum, self.batches_per_epoch - group_start)
            ends_group = p.batches_done - group_start == group_len - 1
            losses = self._forward_backward(batch, group_len, sync=ends_group)
            stop = None
            if ends_group:
                self._optimizer_step()
                _postfix(bar, losses, self.lr)
                stop = "time_budget" if self._out_of_time() else None
            if self.cfg.max_iterations is not None and p.iteration >= self.cfg.max_iterations:
                stop = "max_iterations"
            if stop:
                self._flush_window()
                return stop
        self._flush_window()
        return None

    def _forward_backward(
        self, batch: dict[str, Any], group_len: int, sync: bool
    ) -> dict[str, torch.Tensor]:
        """One micro-batch: forward (bf16 autocast), losses in fp32, scaled backward."""
        info, p = self.info, self.progress
        bev = batch["bev"].to(info.device, memory_format=self.memory_format, non_blocking=True)
        targets = _to_device(batch["targets"], info.device)
        # under DDP, gradients are all-reduced only on the last micro-batch of a group
        no_sync = info.distributed and not sync
        with self.net.no_sync() if no_sync else contextlib.nullcontext():  # type: ignore[operator]
            with self._autocast():
                out = self.net(bev)
            losses = self.loss_fn(_float_outputs(out), targets)
            (losses["total"] / group_len).backward()
        p.iteration += 1
        p.batches_done += 1
        n = len(bev)
        meter, t, n_seen = self._window
        meter.add({k: float(v.detach()) for k, v in losses.items()}, n)
        self._window = (meter, t, n_seen + n * info.world_size)
        self._samples += n * info.world_size
        return losses

    def _optimizer_step(self) -> None:
        """Clip, step Adam and the schedule; log every ``log_every`` steps."""
        if self.cfg.optim.grad_clip:
            torch.nn.utils.clip_grad_norm_(self.model.parameters(), self.cfg.optim.grad_clip)
        self.optimizer.step()
        self.optimizer.zero_grad(set_to_none=True)
        self.scheduler.step()
        p = self.progress
        p.step += 1
        if p.step % self.cfg.log_every == 0:
            self._flush_window()

    def _flush_window(self) -> None:
        """Log the mean losses and samples/s of the micro-batches since the last train row."""
        meter, t, n_seen = self._window
        if not meter.count:
            return
        dt = time.perf_counter() - t
        self._train_time += dt
        self._log("train", {**meter.mean(), "samples_per_s": n_seen / max(dt, 1e-9)})
        self._window = (_Meter(), time.perf_counter(), 0)

    def _validate_and_keep_best(self, epoch_done: int) -> None:
        """Validation loss (train loss without a val split); a new best goes to best.pt."""
        t = time.perf_counter()
        p = self.progress
        p.last_val = self._validate()
        self._val_time = time.perf_counter() - t
        monitored = p.last_val if p.last_val is not None else self._window_total()
        if monitored is not None and (p.best_loss is None or monitored < p.best_loss):
            p.best_loss, p.best_epoch = monitored, epoch_done
            self._save(self.paths.best, epoch_done)

    def _validate(self) -> float | None:
        """Mean losses over the validation split (all ranks), logged; returns the total."""
        if self.val_loader is None:
            return None
        self.net.eval()
        meter = _Meter()
        with torch.no_grad():
            for batch in self.val_loader:
                bev = batch["bev"].to(
                    self.info.device, memory_format=self.memory_format, non_blocking=True
                )
                targets = _to_device(batch["targets"], self.info.device)
                with self._autocast():
                    out = self.net(bev)
                losses = self.loss_fn(_float_outputs(out), targets)
                meter.add({k: float(v) for k, v in losses.items()}, len(bev))
        self.net.train()
        means = meter.mean(self.info)
        self._log("val", means)
        return means["total"]

    # setup ------------------------------------------------------------------------------
    def _setup(self) -> None:
        """Data, model, loss, Adam, the cosine schedule, logs."""
        cfg, info = self.cfg, self.info
        seed_everything(cfg.seed + info.rank)
        if info.is_main:
            self.paths.root.mkdir(parents=True, exist_ok=True)
        if self.resume and not self.paths.last.is_file():
            raise ConfigError(f"--resume: no checkpoint {self.paths.last}")
        from coopmap.model import CoopLoss, LossWeights, build_model

        self.model = build_model(cfg.preset, **cfg.model_overrides)  # type: ignore[arg-type]
        self.model_cfg = self.model.config
        self.loss_fn = CoopLoss(LossWeights(**(cfg.loss_weights or {})), seg_loss=cfg.seg_loss)
        self._setup_data()

        cuda = info.device.type == "cuda"
        self.amp = cfg.amp and (cuda or cfg.amp_cpu)
        channels_last = cfg.channels_last and cuda
        self.memory_format = torch.channels_last if channels_last else torch.contiguous_format
        self.model = self.model.to(info.device).to(memory_format=self.memory_format)
        self.net: torch.nn.Module = self.model
        if info.distributed:
            ids = [info.local_rank] if cuda else None
            self.net = torch.nn.parallel.DistributedDataParallel(self.model, device_ids=ids)
        if cuda:
            torch.cuda.reset_peak_memory_stats(info.device)
        self.optimizer = torch.optim.Adam(
            self.model.parameters(), lr=cfg.optim.lr, weight_decay=cfg.optim.weight_decay
        )
        self.accum = cfg.accumulation_steps(info.world_size)
        self.batches_per_epoch = len(self.train_loader)
        self.schedule = CosineSchedule(
            cfg.epochs,
            math.ceil(self.batches_per_epoch / self.accum),
            cfg.optim.min_lr_factor,
            per_iteration=cfg.optim.schedule == "iteration",
        )
        self.scheduler = torch.optim.lr_scheduler.LambdaLR(self.optimizer, self.schedule)

        self.log = CsvLog(self.paths.log) if info.is_main else None
        self.writer = _tensorboard_writer(cfg.tensorboard and info.is_main, self.paths.tensorboard)
        self._samples, self._train_time, self._val_time = 0, 0.0, 0.0
        self._epoch_s: list[float] = []  # durations of the epochs of this invocation
        self._window = (_Meter(), time.perf_counter(), 0)
        self._budget_s = cfg.time_budget_min * 60.0 if cfg.time_budget_min else math.inf

    def _setup_data(self) -> None:
        cfg, d = self.cfg, self.cfg.data
        train_src, val_src = self._sources()
        geometry, down = self.model_cfg.geometry, self.model_cfg.down_ratio

        def make_set(src: Any, augment: bool, limit: int | None) -> BEVTrainingSet:
            n = len(src) if limit is None else min(limit, len(src))
            return BEVTrainingSet(
                src,
                geometry,
                down,
                augment=cfg.augment if augment else None,
                seed=cfg.seed,
                indices=range(n),
                max_objects=d.max_objects,
                ground_relative=d.ground_relative,
                cache=d.cache == "memory",
                ignore_unlabelled_heat=d.ignore_unlabelled_heat,
            )

        train_set = make_set(train_src, True, d.max_train_samples)
        self.train_loader, self.train_sampler = self._loader(train_set, shuffle=True)
        self.val_loader: DataLoader | None = None
        if val_src is not None and len(val_src):
            self.val_loader = self._loader(
                make_set(val_src, False, d.max_val_samples), shuffle=False
            )[0]

    def _sources(self) -> tuple[Any, Any]:
        train_src, val_src = self._train_source, self._val_source
        if train_src is None:
            from coopmap.dataset import DatasetSplit

            if self.data_root is None:
                raise DatasetError("no training data: give a data directory")
            root = self.data_root
            if not (root / "train").is_dir():
                raise DatasetError(
                    f"{root} has no train/ split (run `coopmap generate --out {root}`)"
                )
            train_src = DatasetSplit(root / "train")
            if val_src is None and (root / "val").is_dir():
                val_src = DatasetSplit(root / "val")
        return train_src, val_src

    def _loader(self, ds: BEVTrainingSet, shuffle: bool) -> tuple[DataLoader, EpochSampler]:
        d, info = self.cfg.data, self.info
        sampler = EpochSampler(len(ds), shuffle, self.cfg.seed, info.rank, info.world_size)
        kw: dict[str, Any] = {}
        if d.workers > 0:
            kw = {"persistent_workers": True, "prefetch_factor": d.prefetch_factor}
        loader = DataLoader(
            ds,
            batch_size=d.batch_size,
            sampler=sampler,
            num_workers=d.workers,
            collate_fn=collate_batch,
            pin_memory=info.device.type == "cuda",
            drop_last=False,
            **kw,
        )
        return loader, sampler

    def _write_config(self) -> None:
        """RUN_DIR/config.yaml: the resolved TrainConfig, with the run's facts as comments."""
        if not self.info.is_main:
            return
        d, info = self.cfg.data, self.info
        header = [
            "# coopmap train: resolved configuration (loadable with --config)",
            f"# data: {self.data_root}",
            f"# device: {info.device}  world_size: {info.world_size}  bf16 autocast: {self.amp}",
            f"# batch_size {d.batch_size} x accumulation {self.accum} x world {info.world_size}"
            f" = effective batch {d.batch_size * self.accum * info.world_size}",
            f"# model input grid: {self.model_cfg.geometry.rows}x{self.model_cfg.geometry.cols}",
        ]
        body = yaml.safe_dump(self.cfg.model_dump(mode="json"), sort_keys=False)
        self.paths.config.write_text("\n".join(header) + "\n" + body)

    # checkpoints ------------------------------------------------------------------------
    def _save(self, path: Path, epoch_done: int) -> None:
        """Model + meta via ``coopmap.model.save_checkpoint``.

        ``last.pt`` also holds meta["resume"]: progress, optimizer, schedule and RNG state;
        ``best.pt`` holds the weights and the run facts only (half the size).
        """
        if not self.info.is_main:
            return
        from coopmap.model import save_checkpoint

        p = self.progress
        meta: dict[str, Any] = {
            "preset": self.cfg.preset,
            "train_config": self.cfg.model_dump(mode="json"),
            "epoch": epoch_done,
            "val_loss": p.last_val,
            "step": p.step,
        }
        if path == self.paths.last:
            meta["resume"] = {
                **asdict(p),
                "optimizer": self.optimizer.state_dict(),
                "scheduler": self.scheduler.state_dict(),
                "rng": _rng_state(),
            }
        tmp = path.with_suffix(".tmp")
        save_checkpoint(tmp, self.model, **meta)
        tmp.replace(path)

    def _restore(self) -> None:
        """Model, optimizer, schedule, progress and RNG state from last.pt."""
        from coopmap.model.checkpoint import read_checkpoint

        ckpt = read_checkpoint(self.paths.last)
        if ckpt is None or "resume" not in ckpt.get("meta", {}):
            raise ConfigError(f"--resume: {self.paths.last} is not a coopmap training checkpoint")
        state = ckpt["meta"]["resume"]
        self.model.load_state_dict(ckpt["state_dict"])
        self.optimizer.load_state_dict(state["optimizer"])
        self.scheduler.load_state_dict(state["scheduler"])
        # the schedule follows this invocation's --epochs and batch settings
        self.schedule.total_epochs = float(self.cfg.epochs)
        self.schedule.steps_per_epoch = math.ceil(self.batches_per_epoch / self.accum)
        self._apply_schedule()
        _set_rng_state(state["rng"])
        self.progress = Progress(**{f.name: state[f.name] for f in fields(Progress)})
        if self.progress.batches_done >= self.batches_per_epoch:
            self.progress.epoch += 1
            self.progress.batches_done = 0

    # helpers ----------------------------------------------------------------------------
    @property
    def lr(self) -> float:
        return float(self.optimizer.param_groups[0]["lr"])

    def _autocast(self) -> contextlib.AbstractContextManager[Any]:
        return torch.autocast(self.info.device.type, dtype=torch.bfloat16, enabled=self.amp)

    def _out_of_time(self) -> bool:
        """True on every rank when training on would leave no time for the last validation."""
        late = time.perf_counter() - self._t0 + self._val_time > self._budget_s
        if self.info.distributed and math.isfinite(self._budget_s):
            flag = torch.tensor([float(late)], device=self.info.device)
            dist.all_reduce(flag, op=dist.ReduceOp.MAX)
            late = bool(flag.item())
        return late

    def _fit_schedule_to_budget(self) -> None:
        """With ``fit_epochs_to_budget``: set the schedule's E to the epochs the budget allows.

        After every epoch: E = epochs done + remaining time / mean epoch time of this run
        (training and validation, setup excluded), capped by ``epochs``, so the cosine
        decay reaches its floor when the budget runs out.
        """
        if not (self.cfg.fit_epochs_to_budget and math.isfinite(self._budget_s)):
            return
        remaining = self._budget_s - (time.perf_counter() - self._t0)
        per_epoch = sum(self._epoch_s) / len(self._epoch_s)
        fitted = self.epochs_done + max(0, math.floor(remaining / per_epoch))
        self.schedule.total_epochs = float(min(max(fitted, 1), self.cfg.epochs))
        self._apply_schedule()

    def _apply_schedule(self) -> None:
        """Set every group's lr from the schedule at the current step (after it changed)."""
        for group, base in zip(self.optimizer.param_groups, self.scheduler.base_lrs, strict=True):
            group["lr"] = base * self.schedule(self.scheduler.last_epoch)

    def _log(self, phase: str, values: dict[str, float]) -> None:
        p = self.progress
        row = {
            "phase": phase,
            "epoch": p.epoch,
            "iteration": p.iteration,
            "step": p.step,
            "lr": self.lr,
            "wall_s": time.perf_counter() - self._t0,
            "peak_mem_mb": _peak_mem_mb(self.info.device),
            **values,
        }
        if self.log is not None:
            self.log.write(row)
        for k, v in values.items():
            self.writer.add_scalar(f"{phase}/{k}", v, p.step)
        if phase == "train":
            self.writer.add_scalar("train/lr", self.lr, p.step)

    def _window_total(self) -> float | None:
        """The last logged training total loss (the monitor when there is no val split)."""
        if self.log is None or not self.log.path.is_file():
            return None
        with self.log.path.open() as f:
            rows = [r for r in csv.DictReader(f) if r.get("phase") == "train" and r.get("total")]
        return float(rows[-1]["total"]) if rows else None

    def _summary(self, stopped_by: str) -> TrainSummary:
        p, d = self.progress, self.cfg.data
        return TrainSummary(
            epochs_done=self.epochs_done,
            iterations=p.iteration,
            steps=p.step,
            best_epoch=p.best_epoch,
            best_val_loss=p.best_loss,
            last_val_loss=p.last_val,
            samples_per_s=self._samples / self._train_time if self._train_time else 0.0,
            wall_s=time.perf_counter() - self._t0,
            stopped_by=stopped_by,
            accumulation_steps=self.accum,
            effective_batch=d.batch_size * self.accum * self.info.world_size,
            device=str(self.info.device),
            peak_mem_mb=_peak_mem_mb(self.info.device),
            paths=self.paths,
        )


def _progress_bar(loader: DataLoader, epoch: int, epochs: int, enabled: bool) -> Any:
    from tqdm.auto import tqdm

    desc = f"epoch {epoch + 1}/{epochs}"
    return tqdm(loader, desc=desc, disable=not enabled, leave=False, dynamic_ncols=True)


def _postfix(bar: Any, losses: dict[str, torch.Tensor], lr: float) -> None:
    bar.set_postfix(loss=f"{float(losses['total'].detach()):.3f}", lr=f"{lr:.2e}", refresh=False)


def train_model(
    cfg: TrainConfig,
    data_root: str | Path | None,
    out_dir: str | Path,
    resume: bool = False,
    **sources: Any,
) -> TrainSummary:
    """Train ``cfg`` on ``data_root`` into ``out_dir`` (see :class:`Trainer`)."""
    return Trainer(cfg, data_root, out_dir, resume=resume, **sources).fit()
