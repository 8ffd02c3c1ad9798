"""Bad input to the map builder: sanity limits, rate-limited warnings, counted drops.

The builder must survive anything a robot (or a broken network) may send: non-finite
or absurd boxes, class maps of the wrong size, poses that jump, late frames. What
cannot be used is dropped and counted in ``MapBuilder.stats``; each kind of problem is
logged at most once per ``limits.warn_period`` s (:class:`RateLimitedWarner`), with how
many were suppressed since the last message.
"""

from __future__ import annotations

import contextlib
import logging
import math
import time
from collections.abc import Callable

import numpy as np

from coopmap.boxes import Boxes
from coopmap.classes import NUM_CLASSES
from coopmap.mapping.config import LimitsConfig

__all__ = ["RateLimitedWarner", "sane_arrays", "sane_detections"]

_LOG = logging.getLogger("coopmap.mapping")


class RateLimitedWarner:
    """Log each kind of problem at most once per ``period`` s (wall clock).

    ``warn(kind, text)`` logs ``text`` (plus the number suppressed since the last
    message of that kind) through ``log`` (default: the ``coopmap.mapping`` logger's
    warning); every call is counted in :attr:`counts`.
    """

    def __init__(
        self,
        period: float = 10.0,
        log: Callable[[str], object] | None = None,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.period = float(period)
        self.log = log or _LOG.warning
        self.clock = clock
        self.counts: dict[str, int] = {}
        self._last: dict[str, float] = {}
        self._suppressed: dict[str, int] = {}

    def warn(self, kind: str, text: str) -> bool:
        """Count one ``kind`` problem; log ``text`` unless one was logged within the
        period. Returns whether it was logged."""
        self.counts[kind] = self.counts.get(kind, 0) + 1
        now = self.clock()
        last = self._last.get(kind)
        if last is not None and now - last < self.period:
            self._suppressed[kind] = self._suppressed.get(kind, 0) + 1
            return False
        n = self._suppressed.pop(kind, 0)
        more = f" ({n} more since the last message)" if n else ""
        self.log(f"{text}{more}")
        self._last[kind] = now
        return True


def sane_detections(boxes: Boxes, limits: LimitsConfig) -> tuple[np.ndarray, dict[str, int]]:
    """Which detections of one frame are usable (sensor frame); see :func:`sane_arrays`."""
    return sane_arrays(boxes.cls, boxes.params, boxes.score, limits)


def sane_arrays(
    cls: np.ndarray,
    params: np.ndarray,
    score: np.ndarray,
    limits: LimitsConfig,
    cap: bool = True,
) -> tuple[np.ndarray, dict[str, int]]:
    """Which detections of one frame are usable: (N,) class ids, (N, 7) box parameters
    (sensor frame, m / rad) and (N,) scores.

    Returns:
        (N,) bool keep mask and ``{reason: count}`` of the dropped ones: "non_finite"
        (a NaN or inf value or score), "bad_class", "bad_size" (w or l outside
        ``[min_box_size, max_box_size]``), "too_far" (centre farther than
        ``max_distance`` from the sensor), "too_many" (beyond ``max_detections``, the
        least confident go; not checked when ``cap`` is False).
    """
    n = len(cls)
    keep = np.ones(n, bool)
    reasons: dict[str, int] = {}
    if not n:
        return keep, reasons

    def drop(mask: np.ndarray, reason: str) -> None:
        new = mask & keep
        if new.any():
            reasons[reason] = int(new.sum())
            keep[new] = False

    p = np.asarray(params, np.float64).reshape(n, 7)
    score = np.asarray(score, np.float64)
    cls = np.asarray(cls)
    w, length = p[:, 3], p[:, 4]
    lo, hi = limits.min_box_size, limits.max_box_size
    # the usual case: no NaN to compare (counted over all values, no per-row reduction)
    all_finite = (
        np.count_nonzero(np.isfinite(p)) == p.size and np.count_nonzero(np.isfinite(score)) == n
    )
    numbers = np.ones(n, bool) if all_finite else np.isfinite(p).all(axis=1) & np.isfinite(score)
    with np.errstate(invalid="ignore") if not all_finite else contextlib.nullcontext():
        # NaN compares False: counted as non_finite first
        known = (cls >= 0) & (cls < NUM_CLASSES)
        sized = (np.minimum(w, length) >= lo) & (np.maximum(w, length) <= hi)  # (NaN: False)
        near = np.hypot(p[:, 0], p[:, 1]) <= limits.max_distance
    if np.count_nonzero(numbers & known & sized & near) == n and not (
        cap and n > limits.max_detections
    ):
        return keep, reasons  # the usual case: nothing to drop or count
    drop(~numbers, "non_finite")
    drop(~known, "bad_class")
    drop(~sized, "bad_size")
    drop(~near, "too_far")
    if cap and keep.sum() > limits.max_detections:
        idx = np.flatnonzero(keep)
        order = idx[np.argsort(-score[idx], kind="stable")]
        extra = np.zeros(n, bool)
        extra[order[limits.max_detections :]] = True
        drop(extra, "too_many")
    return keep, reasons


def finite(*values: float) -> bool:
    """All values are finite floats."""
    return all(math.isfinite(v) for v in values)
