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

This module is the loop itself (:class:`Trainer`); its parts live beside it:
:mod:`~coopmap.train.schedule` (the cosine decay), :mod:`~coopmap.train.distributed`
(process group, devices, collectives), :mod:`~coopmap.train.logs` (run folder, CSV and
TensorBoard logs, progress bar) and :mod:`~coopmap.train.state` (progress, RNG and the
checkpoint format that ``--resume`` reads). The entry point (``coopmap train``) sets
torch's thread count; the trainer does not.
"""

from __future__ import annotations

import contextlib
import logging
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch
import yaml
from torch.utils.data import DataLoader

from coopmap.errors import ConfigError, CoopmapError, DatasetError, ModelError
from coopmap.train.config import TrainConfig
from coopmap.train.data import BEVTrainingSet, EpochSampler, collate_batch
from coopmap.train.distributed import any_rank, cleanup_distributed, setup_distributed
from coopmap.train.logs import (
    CsvLog,
    Meter,
    RunPaths,
    last_train_total,
    peak_mem_mb,
    progress_bar,
    show_losses,
    tensorboard_writer,
)
from coopmap.train.schedule import CosineSchedule
from coopmap.train.state import (
    Progress,
    read_resume_state,
    run_meta,
    seed_everything,
    set_rng_state,
    write_checkpoint,
)

log = logging.getLogger(__name__)

__all__ = ["TrainSummary", "Trainer", "train_model"]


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


def cpu_bf16_native() -> bool:
    """True where the CPU has bf16 arithmetic (AMX tiles or AVX512-BF16).

    Elsewhere (AVX2 only, e.g. many AMD EPYC) oneDNN emulates bf16 and a training step
    takes tens of times longer than in fp32.
    """
    cpu = torch.cpu
    checks = ("_is_amx_tile_supported", "_is_avx512_bf16_supported")
    return any(bool(getattr(cpu, name, lambda: False)()) for name in checks)


def _to_device(obj: Any, device: torch.device) -> Any:
    if isinstance(obj, torch.Tensor):
        return obj.to(device, non_blocking=True)
    if isinstance(obj, dict):
        return {k: _to_device(v, device) for k, v in obj.items()}
    return obj


def _float_outputs(out: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
    """Model outputs cast to float32, so the losses are computed outside bf16."""
    return {k: v.float() for k, v in out.items()}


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

    _t_first_step: float | None  # perf_counter after this invocation's first optimizer step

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
            except CoopmapError as err:  # a bad sample mid-epoch: keep what was trained
                self._save(self.paths.last, self.epochs_done)
                reason = str(err)
                if "Traceback" in reason:  # re-raised from a DataLoader worker: its last line
                    reason = reason.strip().splitlines()[-1].split("Error: ", 1)[-1]
                raise type(err)(
                    f"{reason} (training stopped; {self.paths.last} kept for --resume)"
                ) from None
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
        self._window = (Meter(), time.perf_counter(), 0)
        bar = progress_bar(self.train_loader, epoch, self.cfg.epochs, self.info.is_main)
        for batch in bar:
            # this micro-batch's accumulation group (the epoch's last group may be shorter)
            group_start = (p.batches_done // accum) * accum
            group_len = min(accum, self.batches_per_epoch - group_start)
            ends_group = p.batches_done - group_start == group_len - 1
            losses = self._forward_backward(batch, group_len, sync=ends_group)
            stop = None
            if ends_group:
                self._optimizer_step()
                show_losses(bar, losses, self.lr)
                self._fit_schedule_within_epoch()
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
        if self._t_first_step is None:  # the pace is measured from the end of the first step
            self._first_step = self.scheduler.last_epoch
            self._t_first_step = time.perf_counter()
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
        self._window = (Meter(), time.perf_counter(), 0)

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
        meter = Meter()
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
        if cfg.init_weights and not self.resume:  # warm start (a resumed run has its own)
            from coopmap.model import default_weights_path, load_checkpoint
            from coopmap.model.checkpoint import load_state_dict_checked

            src = default_weights_path() if cfg.init_weights == "shipped" else cfg.init_weights
            init, _ = load_checkpoint(src)
            fresh = warm_start(self.model, init.state_dict())
            if fresh is None:  # the checked load names the missing / reshaped tensors
                what = f"init_weights {src} do not fit preset {cfg.preset!r}"
                try:
                    load_state_dict_checked(self.model, init.state_dict(), what)
                except ModelError as err:
                    raise ConfigError(str(err)) from None
                raise ConfigError(what)
            if fresh and info.is_main:
                log.info(
                    "init_weights %s: %d tensors start fresh (segmentation / axis head)", src, fresh
                )
            del init
        self.model_cfg = self.model.config
        hm_w = cfg.heatmap_weights()
        self.loss_fn = CoopLoss(
            LossWeights(**(cfg.loss_weights or {})),
            seg_loss=cfg.seg_loss,
            heatmap_class_weights=None if hm_w is None else torch.tensor(hm_w),
        )
        self._setup_data()

        cuda = info.device.type == "cuda"
        self.amp = cfg.amp and (cuda or cfg.amp_cpu)
        if self.amp and not cuda and not cpu_bf16_native():
            if info.is_main:
                log.warning(
                    "amp_cpu: this CPU has neither AMX nor AVX512-BF16, so bf16 would be "
                    "emulated (about 60x slower than fp32 on an AVX2 EPYC); training in fp32"
                )
            self.amp = False
        channels_last = cfg.channels_last and (cuda or cfg.channels_last_cpu)
        self.memory_format = torch.channels_last if channels_last else torch.contiguous_format
        self.model = self.model.to(info.device).to(memory_format=self.memory_format)
        self.net: torch.nn.Module = self.model
        if info.distributed:
            ids = [info.local_rank] if cuda else None
            self.net = torch.nn.parallel.DistributedDataParallel(self.model, device_ids=ids)
        if cfg.compile:  # compiles at the first forward; the weights stay those of self.model
            self.net = torch.compile(self.net)  # type: ignore[assignment]
        if cuda:
            torch.cuda.reset_peak_memory_stats(info.device)
        self.optimizer = torch.optim.Adam(
            param_groups(self.model, cfg.optim.lr, cfg.optim.lr_factors),
            lr=cfg.optim.lr,
            weight_decay=cfg.optim.weight_decay,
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
        self.writer = tensorboard_writer(cfg.tensorboard and info.is_main, self.paths.tensorboard)
        self._samples, self._train_time, self._val_time = 0, 0.0, 0.0
        self._epoch_s: list[float] = []  # durations of the epochs of this invocation
        self._first_step = 0  # global optimizer step and time after this invocation's first
        self._t_first_step = None
        self._window = (Meter(), time.perf_counter(), 0)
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
            train_src.check(self.cfg.data.max_train_samples)  # bad samples: stop before training
            if val_src is None and (root / "val").is_dir():
                val_src = DatasetSplit(root / "val")
                val_src.check(self.cfg.data.max_val_samples)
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
        resume = (self.optimizer, self.scheduler) if path == self.paths.last else None
        meta = run_meta(
            self.cfg.preset, self.cfg.model_dump(mode="json"), epoch_done, self.progress, resume
        )
        write_checkpoint(path, self.model, meta)

    def _restore(self) -> None:
        """Model, optimizer, schedule, progress and RNG state from last.pt."""
        state = read_resume_state(self.paths.last)
        from coopmap.model.checkpoint import load_state_dict_checked

        load_state_dict_checked(
            self.model,
            state.state_dict,
            f"--resume: {self.paths.last} holds another model (another --preset or model "
            "overrides than the run's?)",
        )
        self.optimizer.load_state_dict(state.optimizer)
        self.scheduler.load_state_dict(state.scheduler)
        # the schedule follows this invocation's --epochs and batch settings
        self.schedule.total_epochs = float(self.cfg.epochs)
        self.schedule.steps_per_epoch = math.ceil(self.batches_per_epoch / self.accum)
        self._apply_schedule()
        set_rng_state(state.rng)
        self.progress = state.progress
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
        return any_rank(late, self.info) if math.isfinite(self._budget_s) else late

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

    def _fit_schedule_within_epoch(self) -> None:
        """With ``fit_epochs_to_budget`` and a per-iteration schedule, before this
        invocation has finished an epoch: after its 10th optimizer step and every 100th
        after, set the schedule's E (fractional) to the steps the budget allows at this
        invocation's pace, so the cosine reaches its floor when the budget runs out even
        when one epoch takes longer than the budget (a slow CPU)."""
        cfg = self.cfg
        if not (cfg.fit_epochs_to_budget and math.isfinite(self._budget_s)):
            return
        if self._epoch_s or not self.schedule.per_iteration or self._t_first_step is None:
            return
        n = self.scheduler.last_epoch - self._first_step  # steps of this invocation
        if n != 10 and (n < 100 or n % 100):
            return
        elapsed = time.perf_counter() - self._t_first_step
        remaining = self._budget_s - (time.perf_counter() - self._t0)
        steps_left = max(0.0, remaining) * n / max(elapsed, 1e-9)
        fitted = (self.scheduler.last_epoch + steps_left) / self.schedule.steps_per_epoch
        self.schedule.total_epochs = float(min(max(fitted, 1e-3), cfg.epochs))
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
            "peak_mem_mb": peak_mem_mb(self.info.device),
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
        return None if self.log is None else last_train_total(self.log.path)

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
            peak_mem_mb=peak_mem_mb(self.info.device),
            paths=self.paths,
        )


def train_model(
    cfg: TrainConfig,
    data_root: str | Path | None,
    out_dir: str | Path,
    resume: bool = False,
    **sources: Any,
) -> TrainSummary:
    """Train ``cfg`` on ``data_root`` into ``out_dir`` (see :class:`Trainer`)."""
    return Trainer(cfg, data_root, out_dir, resume=resume, **sources).fit()


AXIS_HEAD_PREFIX = "det_head.heads.axis."


def param_groups(
    model: torch.nn.Module, lr: float, factors: dict[str, float]
) -> list[dict[str, Any]]:
    """Adam groups: every parameter at ``lr`` (group 0), except those whose name starts
    with a prefix of ``factors``, at ``lr * factor`` (one group per prefix, in its order;
    the first prefix that matches wins).

    Raises:
        ConfigError: a prefix that names no parameter (a typo would train nothing faster).
    """
    groups: dict[str, list[torch.nn.Parameter]] = {p: [] for p in factors}
    rest: list[torch.nn.Parameter] = []
    for name, param in model.named_parameters():
        prefix = next((p for p in factors if name.startswith(p)), None)
        (rest if prefix is None else groups[prefix]).append(param)
    empty = [p for p, params in groups.items() if not params]
    if empty:
        raise ConfigError(f"optim.lr_factors: no parameter of the model starts with {empty}")
    return [{"params": rest, "lr": lr}] + [
        {"params": params, "lr": lr * factors[p]} for p, params in groups.items()
    ]


def warm_start(model: torch.nn.Module, state: dict[str, torch.Tensor]) -> int | None:
    """Load ``state`` into ``model`` for a warm start; return how many of the model's
    tensors kept their fresh initialisation, or None when the state does not fit.

    Every tensor outside ``seg_head.`` and the ``axis`` head must be present with its
    shape; the segmentation head may differ (a switch from the ``fcn8`` to the ``fpn``
    head starts it fresh), and a ``yaw_axis`` model warm-started from one without the
    axis output starts that head's 1x1 readout fresh, its 3x3 convs copied from the
    ``direction`` head's (features that already see the orientation).
    """
    own = model.state_dict()
    axis = [k for k in own if k.startswith(AXIS_HEAD_PREFIX)]
    body = [k for k in own if not k.startswith("seg_head.") and k not in axis]
    if any(k not in state or state[k].shape != own[k].shape for k in body):
        return None
    head = [k for k in own if k.startswith("seg_head.")]
    fits = [k for k in head if k in state and state[k].shape == own[k].shape]
    keep_head = len(fits) == len(head) and not any(
        k.startswith("seg_head.") and k not in own for k in state
    )
    keep_axis = all(k in state and state[k].shape == own[k].shape for k in axis)
    load = {k: state[k] for k in body + (head if keep_head else []) + (axis if keep_axis else [])}
    if not keep_axis:
        for k in axis:  # det_head.heads.axis.<level>.0.weight: the 3x3 conv
            src = k.replace(AXIS_HEAD_PREFIX, "det_head.heads.direction.", 1)
            if k.split(".")[4] == "0" and src in state and state[src].shape == own[k].shape:
                load[k] = state[src]
    model.load_state_dict(load, strict=False)
    return (0 if keep_head else len(head)) + sum(k not in load for k in axis)
