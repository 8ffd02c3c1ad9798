"""Training of the multi-task network (DESIGN.md §2 "Training").

``train_model(cfg, data_root, out_dir)`` runs :class:`Trainer`: Adam with the paper's
cosine decay, gradient accumulation to the effective batch, point-cloud augmentation
before BEV encoding (:mod:`coopmap.train.augment`), on-the-fly encoding in DataLoader
workers (:mod:`coopmap.train.data`), validation loss, best / last checkpoints, CSV and
TensorBoard logs; bf16 autocast, channels_last and DDP on CUDA. The loop's parts:
:mod:`~coopmap.train.schedule`, :mod:`~coopmap.train.distributed`,
:mod:`~coopmap.train.logs`, :mod:`~coopmap.train.state` (the checkpoint format).
"""

from coopmap.train.augment import IGNORE, SceneTransform, augment_sample, sample_transform
from coopmap.train.config import (
    AugmentConfig,
    DataConfig,
    OptimConfig,
    TrainConfig,
    load_train_config,
)
from coopmap.train.data import HEAT_IGNORE, BEVTrainingSet, EpochSampler, collate_batch
from coopmap.train.distributed import DistInfo, setup_distributed
from coopmap.train.logs import RunPaths
from coopmap.train.loop import Trainer, TrainSummary, train_model
from coopmap.train.schedule import CosineSchedule, lr_factor
from coopmap.train.state import Progress

__all__ = [
    "HEAT_IGNORE",
    "IGNORE",
    "AugmentConfig",
    "BEVTrainingSet",
    "CosineSchedule",
    "DataConfig",
    "DistInfo",
    "EpochSampler",
    "OptimConfig",
    "Progress",
    "RunPaths",
    "SceneTransform",
    "TrainConfig",
    "TrainSummary",
    "Trainer",
    "augment_sample",
    "collate_batch",
    "load_train_config",
    "lr_factor",
    "sample_transform",
    "setup_distributed",
    "train_model",
]
