"""Training configuration (DESIGN.md §2 "Training"): one pydantic model per concern.

Presets live in ``configs/train/<name>.yaml`` (``default`` = the paper's recipe,
``cpu_small`` = what fits the 2-core development machine).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Literal

from pydantic import Field, field_validator, model_validator

from coopmap.config import StrictModel, load_config, preset_path

__all__ = [
    "AugmentConfig",
    "DataConfig",
    "OptimConfig",
    "TrainConfig",
    "load_train_config",
]


class AugmentConfig(StrictModel):
    """Point-cloud augmentation, applied before BEV encoding (sensor frame, m / rad).

    A horizontal flip (y -> -y, yaw -> -yaw) with probability ``flip_p``; with probability
    ``shift_rotate_p`` both a rotation about the sensor's z axis drawn from
    U(-max_rotation, max_rotation) and a translation along x drawn from
    U(-max_shift_x, max_shift_x).
    """

    enabled: bool = True
    flip_p: float = Field(default=0.5, ge=0.0, le=1.0)
    shift_rotate_p: float = Field(default=0.66, ge=0.0, le=1.0)
    max_shift_x: float = Field(default=1.3, ge=0.0)
    max_rotation: float = Field(default=math.pi / 6, ge=0.0, le=math.pi)


class OptimConfig(StrictModel):
    """Adam with the paper's cosine decay: factor ((1 + cos(pi e / E)) / 2) * (1 - f) + f.

    ``f = min_lr_factor`` (0.1: 1e-3 decays to 1e-4). ``schedule`` "epoch" steps the
    factor once per epoch, "iteration" evaluates it at the fractional epoch of every
    optimizer step. ``lr_factors`` maps a parameter-name prefix to a multiplier of
    ``lr`` for the parameters under it (their own Adam group on the same schedule): a
    head that a warm start left fresh learns at a from-scratch rate beside a fine-tuned
    body.
    """

    lr: float = Field(default=1e-3, gt=0.0)
    min_lr_factor: float = Field(default=0.1, ge=0.0, le=1.0)
    weight_decay: float = Field(default=0.0, ge=0.0)
    schedule: Literal["epoch", "iteration"] = "iteration"
    grad_clip: float | None = Field(default=10.0, gt=0.0)
    lr_factors: dict[str, float] = Field(default_factory=dict)

    @field_validator("lr_factors")
    @classmethod
    def _positive_factors(cls, v: dict[str, float]) -> dict[str, float]:
        bad = {k: f for k, f in v.items() if not f > 0 or not k}
        if bad:
            raise ValueError(f"lr_factors need non-empty prefixes and factors > 0, got {bad}")
        return v


class DataConfig(StrictModel):
    """Data loading: micro-batch size, effective batch (by accumulation), workers."""

    batch_size: int = Field(default=4, ge=1, description="samples per forward pass per process")
    effective_batch: int = Field(
        default=64, ge=1, description="samples per optimizer step (all processes)"
    )
    workers: int = Field(default=2, ge=0)
    prefetch_factor: int = Field(default=2, ge=1)
    max_objects: int = Field(default=64, ge=1)
    ground_relative: bool = False
    cache: Literal["none", "memory"] = Field(
        default="none",
        description="'memory': keep decoded samples (points, boxes, seg) in each worker",
    )
    ignore_unlabelled_heat: bool = Field(
        default=True,
        description="heatmap loss ignores cells whose points come from outside the labels",
    )
    max_train_samples: int | None = Field(default=None, ge=1)
    max_val_samples: int | None = Field(default=None, ge=1)


class TrainConfig(StrictModel):
    """Everything ``coopmap train`` needs besides the data and output paths."""

    preset: str = "fast"
    epochs: int = Field(default=300, ge=1)
    seed: int = 0
    val_every: int = Field(default=1, ge=1, description="validation loss every K epochs")
    device: Literal["auto", "cpu", "cuda"] = "auto"
    amp: bool = Field(
        default=True, description="bf16 autocast on CUDA (ignored on CPU unless amp_cpu)"
    )
    amp_cpu: bool = False
    channels_last: bool = Field(
        default=True,
        description="channels_last memory format on CUDA (on CPU too if channels_last_cpu)",
    )
    channels_last_cpu: bool = Field(
        default=False,
        description="channels_last also on CPU (oneDNN's native layout; no reorders per conv)",
    )
    compile: bool = Field(
        default=False,
        description="torch.compile the network (inductor; compiles at the first micro-batch)",
    )
    threads: int | None = Field(
        default=None, ge=1, description="torch CPU threads (None: torch default)"
    )
    time_budget_min: float | None = Field(default=None, gt=0.0)
    fit_epochs_to_budget: bool = Field(
        default=False,
        description="with a time budget: shrink the schedule's E so the cosine decay ends "
        "when the budget does (after every epoch; with the per-iteration schedule also within "
        "the first epoch, after its 10th optimizer step and every 100th)",
    )
    max_iterations: int | None = Field(
        default=None,
        ge=1,
        description="stop after this many forward/backward passes (device check)",
    )
    log_every: int = Field(
        default=10, ge=1, description="CSV/TensorBoard row every N optimizer steps"
    )
    tensorboard: bool = True
    loss_weights: dict[str, float] | None = None
    heatmap_class_weights: dict[str, float] = Field(
        default_factory=dict,
        description="per-class weight of the heatmap focal loss by class name (others 1), "
        "e.g. {cart: 2.0} for a class the detector misses",
    )
    seg_loss: Literal["lovasz", "ce", "lovasz+ce", "lovasz+wce", "lovasz_img+wce"] = Field(
        default="lovasz",
        description="segmentation loss: the paper's Lovasz-softmax, cross-entropy, their sum, "
        "Lovasz + class-balanced cross-entropy (median-frequency weights), or the per-image "
        "Lovasz over the metric's classes (those labelled or predicted) + that cross-entropy",
    )
    init_weights: str | None = Field(
        default=None,
        description="warm start: a checkpoint whose weights initialise the network "
        "(same preset); 'shipped' = the shipped model; ignored on --resume",
    )
    model_overrides: dict[str, object] = Field(default_factory=dict)
    augment: AugmentConfig = Field(default_factory=AugmentConfig)
    optim: OptimConfig = Field(default_factory=OptimConfig)
    data: DataConfig = Field(default_factory=DataConfig)

    @model_validator(mode="after")
    def _check(self) -> TrainConfig:
        if self.data.effective_batch < self.data.batch_size:
            raise ValueError(
                f"data.effective_batch ({self.data.effective_batch}) must be >= "
                f"data.batch_size ({self.data.batch_size})"
            )
        return self

    @field_validator("heatmap_class_weights")
    @classmethod
    def _known_classes(cls, v: dict[str, float]) -> dict[str, float]:
        from coopmap.classes import CLASS_NAMES

        unknown = sorted(set(v) - set(CLASS_NAMES))
        if unknown:
            raise ValueError(
                f"heatmap_class_weights: unknown class names {unknown}; "
                f"expected some of {', '.join(CLASS_NAMES)}"
            )
        bad = {k: w for k, w in v.items() if not w > 0}
        if bad:
            raise ValueError(f"heatmap_class_weights must be > 0, got {bad}")
        return v

    def heatmap_weights(self) -> list[float] | None:
        """(14,) heatmap weight per class id, or None when all are 1."""
        from coopmap.classes import CLASS_NAMES

        if not self.heatmap_class_weights:
            return None
        return [float(self.heatmap_class_weights.get(n, 1.0)) for n in CLASS_NAMES]

    def accumulation_steps(self, world_size: int = 1) -> int:
        """Micro-batches per optimizer step: ceil(effective_batch / (batch_size * world))."""
        return max(1, math.ceil(self.data.effective_batch / (self.data.batch_size * world_size)))


def load_train_config(path_or_preset: str | Path = "default") -> TrainConfig:
    """A :class:`TrainConfig` from a YAML file path or a preset name under configs/train/."""
    p = Path(path_or_preset)
    if p.suffix in (".yaml", ".yml") or p.exists():
        return load_config(TrainConfig, p)
    return load_config(TrainConfig, preset_path(str(path_or_preset), "train"))
