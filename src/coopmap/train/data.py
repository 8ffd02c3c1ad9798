"""Training data: dataset samples -> augmented points -> BEV image + network targets.

Every item is produced on the fly in a DataLoader worker: read the sample, draw its
augmentation from a generator seeded by ``(seed, epoch, index)`` (so a run is
reproducible and a resumed run sees the same data), move points, boxes and the mask,
encode the BEV image, encode the targets. The sampler hands ``(epoch, index)`` pairs to
the workers, which is how persistent workers learn the epoch.

Objects are labelled only inside the BEV region, so after a rotation or shift the parts
of the image whose points come from outside it may show unlabelled objects. Their
segmentation cells are 255 (ignored); their heatmap cells are raised to
:data:`HEAT_IGNORE` (just below 1), which the CenterNet focal loss weights by
``(1 - 0.999) ** 4 = 1e-12`` as a negative while never counting it as a centre: the
heatmap loss ignores them too.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
import torch
from torch.utils.data import Dataset, DistributedSampler, Sampler

from coopmap.bev.geometry import BEVGeometry
from coopmap.boxes import Boxes
from coopmap.errors import DatasetError
from coopmap.ground import FloorPose, level_points
from coopmap.train.augment import SceneTransform, augment_sample, sample_transform
from coopmap.train.config import AugmentConfig

__all__ = [
    "HEAT_IGNORE",
    "BEVTrainingSet",
    "EpochSampler",
    "SampleLike",
    "SampleSource",
    "collate_batch",
]


HEAT_IGNORE = 0.999
"""Heatmap target of cells without labels: a negative of weight (1 - 0.999)^4, never a centre."""


class SampleLike(Protocol):
    """What a dataset sample provides (``coopmap.dataset.Sample``)."""

    name: str
    points: np.ndarray  # (N, 4) float32, sensor frame, m
    boxes: Boxes  # sensor frame
    seg: np.ndarray | None  # (rows, cols) uint8 class+1, 255 ignore


class SampleSource(Protocol):
    """A split of a dataset (``coopmap.dataset.DatasetSplit``)."""

    geometry: BEVGeometry  # grid of the segmentation labels

    def __len__(self) -> int: ...
    def __getitem__(self, index: int) -> SampleLike: ...


Encoder = Callable[..., np.ndarray]
TargetEncoder = Callable[..., dict[str, np.ndarray]]


FLOOR_JITTER = (0.02, 0.004)
"""Std of the floor height (m) and tilt (rad) error added when levelling a training scan
with its true mount, so that the network learns to tolerate the floor estimator's error."""


@dataclass
class _Raw:
    points: np.ndarray
    boxes: Boxes
    seg: np.ndarray | None
    floor: FloorPose | None = None


def _default_encoder() -> Encoder:
    from coopmap.bev import encode

    return encode


def _default_target_encoder() -> TargetEncoder:
    from coopmap.model import encode_targets

    return encode_targets


class BEVTrainingSet(Dataset):
    """Items ``{"bev": (3, H, W) float32 tensor, "name": str, **targets}`` of one split.

    Args:
        source: the dataset split (samples in the sensor frame).
        geometry: the network's input BEV grid.
        down_ratio: input cells per output cell (4).
        augment: augmentation settings; None for validation (no augmentation).
        seed: base seed of the per-item generators.
        indices: which samples of ``source`` to use (default all).
        max_objects: capacity of the box targets.
        ground_relative: BEV heights relative to the lowest point (real scans).
        cache: keep in memory (per worker process) the decoded samples, and for an
            unaugmented set (validation) the whole encoded items: from the second epoch on
            a validation item costs no reading, levelling or BEV / target encoding
            (about 1.7 MB per item of the fast preset).
        ignore_unlabelled_heat: raise the heatmap target to :data:`HEAT_IGNORE` where the
            augmented image shows space from outside the labelled region.
        encoder / target_encoder: override ``coopmap.bev.encode`` /
            ``coopmap.model.encode_targets`` (tests).
    """

    def __init__(
        self,
        source: SampleSource,
        geometry: BEVGeometry,
        down_ratio: int = 4,
        augment: AugmentConfig | None = None,
        seed: int = 0,
        indices: Sequence[int] | None = None,
        max_objects: int = 64,
        ground_relative: bool = False,
        cache: bool = False,
        ignore_unlabelled_heat: bool = True,
        encoder: Encoder | None = None,
        target_encoder: TargetEncoder | None = None,
    ) -> None:
        self.source = source
        self.geometry = geometry
        self.seg_geometry: BEVGeometry = getattr(source, "geometry", None) or geometry
        self.down_ratio = down_ratio
        self.augment = augment
        self.seed = seed
        self.indices = list(range(len(source))) if indices is None else list(indices)
        if not self.indices:
            raise DatasetError(f"empty training split ({len(source)} samples in the source)")
        bad = [i for i in self.indices if not 0 <= i < len(source)]
        if bad:
            raise DatasetError(f"sample indices {bad[:5]} out of range for {len(source)} samples")
        self.max_objects = max_objects
        self.ground_relative = ground_relative
        self.cache = cache
        self.ignore_unlabelled_heat = ignore_unlabelled_heat
        self._cache: dict[int, tuple[str, _Raw]] = {}
        self._items: dict[int, dict[str, Any]] = {}  # encoded unaugmented items (cache)
        self._encoder = encoder
        self._target_encoder = target_encoder

    def __len__(self) -> int:
        return len(self.indices)

    def _raw(self, i: int) -> tuple[str, _Raw]:
        j = self.indices[i]
        if j in self._cache:
            return self._cache[j]
        s = self.source[j]
        raw = _Raw(
            np.asarray(s.points, dtype=np.float32), s.boxes, s.seg, getattr(s, "floor", None)
        )
        named = (getattr(s, "name", str(j)), raw)
        if self.cache and self.augment is not None:  # unaugmented sets cache whole items
            self._cache[j] = named
        return named

    def __getitem__(self, key: int | tuple[int, int]) -> dict[str, Any]:
        """Item ``index`` (no augmentation) or ``(epoch, index)`` (augmented per epoch)."""
        epoch, i = key if isinstance(key, tuple) else (0, key)
        if self.augment is None and self.indices[i] in self._items:
            return dict(self._items[self.indices[i]])
        name, raw = self._raw(i)
        points, boxes, seg = raw.points, raw.boxes, raw.seg
        transform = SceneTransform()
        rng = np.random.default_rng([self.seed, epoch, self.indices[i]])
        if raw.floor is not None:  # a raised / tilted scan: into the levelled frame
            floor = raw.floor
            if self.augment is not None:
                dh, dt = FLOOR_JITTER
                floor = FloorPose(
                    floor.height + float(rng.normal(0.0, dh)),
                    floor.roll + float(rng.normal(0.0, dt)),
                    floor.pitch + float(rng.normal(0.0, dt)),
                )
            points = level_points(points, floor)
        if self.augment is not None:
            transform = sample_transform(rng, self.augment)
            points, boxes, seg = augment_sample(
                points, boxes, seg, transform, self.geometry, self.seg_geometry
            )
        encode = self._encoder or _default_encoder()
        encode_targets = self._target_encoder or _default_target_encoder()
        bev = encode(points, self.geometry, ground_relative=self.ground_relative)
        targets = encode_targets(
            boxes,
            seg,
            self.geometry,
            seg_geometry=self.seg_geometry,
            down_ratio=self.down_ratio,
            max_objects=self.max_objects,
        )
        if self.ignore_unlabelled_heat and not transform.is_identity:
            outside = transform.from_outside(
                self.geometry.downsampled(self.down_ratio), self.seg_geometry
            )
            hm = targets["hm_cen"]
            targets["hm_cen"] = np.where(
                outside[None] & (hm < HEAT_IGNORE), np.float32(HEAT_IGNORE), hm
            )
        item = {
            "bev": torch.from_numpy(np.ascontiguousarray(bev, dtype=np.float32)),
            "name": name,
            **targets,
        }
        if self.cache and self.augment is None:
            self._items[self.indices[i]] = item
            return dict(item)
        return item


def collate_batch(items: list[dict[str, Any]]) -> dict[str, Any]:
    """Stack items: ``bev`` (B, 3, H, W), ``names`` list, targets by ``coopmap.model.collate_targets``."""
    from coopmap.model import collate_targets

    bev = torch.stack([it["bev"] for it in items])
    names = [it["name"] for it in items]
    targets = collate_targets(
        [{k: v for k, v in it.items() if k not in ("bev", "name")} for it in items]
    )
    return {"bev": bev, "names": names, "targets": targets}


class EpochSampler(Sampler[tuple[int, int]]):
    """Yields ``(epoch, index)``: a :class:`DistributedSampler`'s order, tagged with the epoch.

    With ``world_size`` 1 this is a seeded shuffle of all items; under DDP every rank
    gets its own shard. ``skip(k)`` drops the first k items of the current epoch (resume
    within an epoch) until the next ``set_epoch``.
    """

    def __init__(
        self, n: int, shuffle: bool, seed: int, rank: int = 0, world_size: int = 1
    ) -> None:
        self.inner: DistributedSampler[int] = DistributedSampler(
            range(n),  # type: ignore[arg-type]  # only its length is used
            num_replicas=world_size,
            rank=rank,
            shuffle=shuffle,
            seed=seed,
        )
        self.epoch = 0
        self._skip = 0

    def set_epoch(self, epoch: int) -> None:
        self.epoch = epoch
        self.inner.set_epoch(epoch)
        self._skip = 0

    def skip(self, k: int) -> None:
        self._skip = max(0, int(k))

    def __len__(self) -> int:
        return len(self.inner) - self._skip

    def __iter__(self) -> Iterator[tuple[int, int]]:
        order = list(self.inner)[self._skip :]
        return iter([(self.epoch, i) for i in order])
