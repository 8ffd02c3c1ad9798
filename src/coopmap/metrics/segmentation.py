"""Per-pixel segmentation scores: the paper's per-sample protocol and a dataset-level IoU.

Class maps hold segmentation values 0..14 (0 background, class id + 1 otherwise).
For each sample and value ``k``, with ``tp``/``fp``/``fn`` the pixels predicted ``k`` and
labelled ``k`` / predicted ``k`` but labelled otherwise / labelled ``k`` but predicted
otherwise:

    precision = tp / (tp + fp)    recall = tp / (tp + fn)    IoU = tp / (tp + fp + fn)

The paper's protocol (Section 3, DESIGN.md §2) skips a class absent from both the
prediction and the ground truth of a sample, scores it otherwise (a ratio 0 / 0, e.g. the
precision of a class present only in the ground truth, counts as 0) and averages over
the samples where it was scored. The dataset-level IoU is computed once from the
confusion matrix summed over all samples. Means "without background" average values
1..14, over the classes that were scored at least once.

Scores are computed on the grid the prediction lives on (the network output, e.g.
152 x 152 or 80 x 80 cells over the BEV region); the 608 x 608 ground truth is reduced to
it by majority vote: :func:`reduce_majority` for plain arrays over the same region; the
dataset evaluation uses the target encoder's ``coopmap.model.targets.reduce_seg_majority``,
which gives the same cells and also handles different regions. Ground-truth pixels of
value 255 (unknown) are not scored.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from coopmap.bev.geometry import majority_vote
from coopmap.classes import CLASS_NAMES, NUM_SEG_CLASSES
from coopmap.errors import InputError

__all__ = [
    "IGNORE_VALUE",
    "SegmentationAccumulator",
    "SegmentationResult",
    "confusion_matrix",
    "reduce_majority",
    "scores_from_confusion",
]

IGNORE_VALUE = 255
"""Ground-truth value of unknown pixels (as ``coopmap.model.targets.IGNORE_INDEX``)."""


def reduce_majority(
    seg: np.ndarray, out_shape: tuple[int, int], num_values: int = NUM_SEG_CLASSES
) -> np.ndarray:
    """Reduce a class map to a coarser grid over the same region by majority vote.

    Each fine cell votes for the coarse cell its centre falls in, so any ratio works
    (608 -> 152 takes 4 x 4 blocks; 608 -> 80 blocks of 7 or 8 cells). Ties go to the
    smallest value (background first).

    Args:
        seg: (H, W) integer class map, values in [0, num_values).
        out_shape: (h, w) of the output grid, h <= H and w <= W.
        num_values: number of distinct values (15 for class + 1 maps).

    Returns:
        (h, w) uint8 class map.
    """
    seg = np.asarray(seg)
    if seg.ndim != 2:
        raise InputError(f"seg must be a 2-D class map, got shape {seg.shape}")
    h_in, w_in = seg.shape
    h, w = int(out_shape[0]), int(out_shape[1])
    if not (0 < h <= h_in and 0 < w <= w_in):
        raise InputError(f"cannot reduce a {h_in}x{w_in} map to {h}x{w}")
    if seg.size and (seg.min() < 0 or seg.max() >= num_values):
        raise InputError(
            f"seg values must lie in 0..{num_values - 1}, got {int(seg.min())}..{int(seg.max())}"
        )
    if (h, w) == (h_in, w_in):
        return seg.astype(np.uint8)
    rows = ((np.arange(h_in) + 0.5) * h / h_in).astype(np.int64)  # coarse row of each fine row
    cols = ((np.arange(w_in) + 0.5) * w / w_in).astype(np.int64)
    return majority_vote(seg, rows, cols, (h, w), num_values).astype(np.uint8)


def confusion_matrix(
    pred: np.ndarray,
    gt: np.ndarray,
    num_values: int = NUM_SEG_CLASSES,
    ignore: int | None = IGNORE_VALUE,
) -> np.ndarray:
    """(V, V) int64 confusion matrix, rows = ground-truth value, columns = predicted value.

    ``pred`` and ``gt`` are integer class maps of the same shape, values in [0, V);
    pixels whose ground truth equals ``ignore`` (255, unknown) are left out.
    """
    pred, gt = np.asarray(pred), np.asarray(gt)
    if pred.shape != gt.shape:
        raise InputError(f"prediction {pred.shape} and ground truth {gt.shape} differ in shape")
    if ignore is not None:
        known = gt != ignore
        pred, gt = pred[known], gt[known]
    for name, arr in (("prediction", pred), ("ground truth", gt)):
        if arr.size and (arr.min() < 0 or arr.max() >= num_values):
            raise InputError(
                f"{name} values must lie in 0..{num_values - 1}, got {int(arr.min())}..{int(arr.max())}"
            )
    idx = gt.astype(np.int64).ravel() * num_values + pred.astype(np.int64).ravel()
    return np.bincount(idx, minlength=num_values * num_values).reshape(num_values, num_values)


def scores_from_confusion(
    conf: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Precision, recall, IoU (V,) float64 of a confusion matrix, and the (V,) bool mask of
    values present in the prediction or the ground truth; 0 / 0 gives 0."""
    conf = np.asarray(conf, dtype=np.float64)
    tp = np.diag(conf)
    fp = conf.sum(axis=0) - tp
    fn = conf.sum(axis=1) - tp
    present = (tp + fp + fn) > 0

    def ratio(num: np.ndarray, den: np.ndarray) -> np.ndarray:
        out: np.ndarray = np.divide(num, den, out=np.zeros_like(num), where=den > 0)
        return out

    return ratio(tp, tp + fp), ratio(tp, tp + fn), ratio(tp, tp + fp + fn), present


@dataclass
class SegmentationResult:
    """Segmentation scores per value 0..14 (index 0 background).

    Attributes:
        precision, recall, iou: (15,) float64, the paper's per-sample averages (NaN for a
            value never present in any sample).
        iou_dataset: (15,) float64 IoU of the summed confusion matrix (NaN if never present).
        n_samples: (15,) int64 samples in which each value was scored.
        confusion: (15, 15) int64 summed confusion matrix (rows ground truth).
        grid: (h, w) of the grid the scores were computed on.
    """

    precision: np.ndarray
    recall: np.ndarray
    iou: np.ndarray
    iou_dataset: np.ndarray
    n_samples: np.ndarray
    confusion: np.ndarray
    grid: tuple[int, int]

    @staticmethod
    def _fg_mean(values: np.ndarray) -> float:
        fg = values[1:]
        fg = fg[np.isfinite(fg)]
        return float(fg.mean()) if len(fg) else float("nan")

    @property
    def miou_without_background(self) -> float:
        """Mean of the paper-protocol IoU over classes 1..14 that were scored."""
        return self._fg_mean(self.iou)

    @property
    def mean_precision_without_background(self) -> float:
        return self._fg_mean(self.precision)

    @property
    def mean_recall_without_background(self) -> float:
        return self._fg_mean(self.recall)

    @property
    def miou_dataset_without_background(self) -> float:
        """Mean of the dataset-level IoU over classes 1..14."""
        return self._fg_mean(self.iou_dataset)

    def to_dict(self) -> dict[str, object]:
        """JSON-ready scores, every value a fraction in [0, 1] or None (never scored).

        ``per_class`` keys are the catalogue's names (classes 1..14); ``background`` is
        value 0. The counts behind them are in :meth:`counts_dict`.
        """

        def entry(k: int) -> dict[str, float | None]:
            return {
                "precision": _num(self.precision[k]),
                "recall": _num(self.recall[k]),
                "iou": _num(self.iou[k]),
                "iou_dataset": _num(self.iou_dataset[k]),
            }

        return {
            "per_class": {name: entry(c + 1) for c, name in enumerate(CLASS_NAMES)},
            "background": entry(0),
            "miou_without_background": _num(self.miou_without_background),
            "mean_precision_without_background": _num(self.mean_precision_without_background),
            "mean_recall_without_background": _num(self.mean_recall_without_background),
            "miou_dataset_without_background": _num(self.miou_dataset_without_background),
        }

    def counts_dict(self) -> dict[str, object]:
        """JSON-ready grid, samples scored per class (background first) and confusion matrix."""
        return {
            "grid": list(self.grid),
            "samples_per_class": {
                name: int(self.n_samples[k]) for k, name in enumerate(("background", *CLASS_NAMES))
            },
            "confusion": self.confusion.tolist(),
        }


def _num(v: float) -> float | None:
    return float(v) if np.isfinite(v) else None


@dataclass
class SegmentationAccumulator:
    """Adds up per-sample scores and the confusion matrix; call :meth:`add` per sample."""

    num_values: int = NUM_SEG_CLASSES
    _sums: np.ndarray = field(init=False)
    _counts: np.ndarray = field(init=False)
    _conf: np.ndarray = field(init=False)
    _grid: tuple[int, int] | None = field(init=False, default=None)

    def __post_init__(self) -> None:
        self._sums = np.zeros((3, self.num_values))
        self._counts = np.zeros(self.num_values, np.int64)
        self._conf = np.zeros((self.num_values, self.num_values), np.int64)

    def add(self, pred: np.ndarray, gt: np.ndarray) -> None:
        """Score one sample: ``pred`` (h, w) predicted values and ``gt`` on the same grid.

        A ``gt`` on a finer grid (e.g. the 608 x 608 label) over the same region is reduced
        by majority vote; ``gt`` pixels of value 255 are not scored.
        """
        pred, gt = np.asarray(pred), np.asarray(gt)
        if pred.ndim != 2:
            raise InputError(f"prediction must be a 2-D class map, got shape {pred.shape}")
        if gt.shape != pred.shape:
            gt = reduce_majority(gt, pred.shape, self.num_values)
        if self._grid is not None and self._grid != pred.shape:
            raise InputError(
                f"prediction grid {pred.shape} differs from earlier samples' {self._grid}"
            )
        self._grid = (int(pred.shape[0]), int(pred.shape[1]))
        conf = confusion_matrix(pred, gt, self.num_values)
        precision, recall, iou, present = scores_from_confusion(conf)
        self._sums[:, present] += np.stack([precision, recall, iou])[:, present]
        self._counts += present
        self._conf += conf

    def result(self) -> SegmentationResult:
        """Scores over every sample added so far."""
        with np.errstate(invalid="ignore", divide="ignore"):
            means = np.where(self._counts > 0, self._sums / self._counts, np.nan)
        _, _, iou_ds, present = scores_from_confusion(self._conf)
        iou_ds = np.where(present, iou_ds, np.nan)
        return SegmentationResult(
            precision=means[0],
            recall=means[1],
            iou=means[2],
            iou_dataset=iou_ds,
            n_samples=self._counts.copy(),
            confusion=self._conf.copy(),
            grid=self._grid or (0, 0),
        )
