"""Approximate-time pairing of message streams by stamp (no message_filters here).

:class:`StampSync` keeps a short queue per stream and emits a set (one item of every
stream) as soon as the item just added has, in every other stream, a partner whose stamp
lies within ``slop`` seconds of its own; the closest partner is taken, and it and
everything older are dropped from the queues. Streams at equal rates with equal stamps
(a detector's PoseArray and Image) pair exactly; a faster stream (odometry) pairs its
nearest item with each slow one. Pure Python, no ROS.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Hashable, Sequence
from typing import Any

from coopmap.errors import ConfigError

__all__ = ["StampSync"]


class StampSync:
    """Pair items of ``keys`` streams whose stamps agree within ``slop`` seconds.

    Args:
        keys: the stream names (e.g. ``("detections", "segmentation")``).
        slop: largest stamp difference in a set, s.
        queue_size: items kept per stream while they wait for partners.
    """

    def __init__(self, keys: Sequence[Hashable], slop: float = 0.05, queue_size: int = 10) -> None:
        if slop < 0:
            raise ConfigError(f"slop must be >= 0 s, got {slop}")
        if len(set(keys)) != len(keys) or len(keys) < 2:
            raise ConfigError(
                f"StampSync needs at least two distinct stream keys, got {list(keys)}"
            )
        self.keys = tuple(keys)
        self.slop = float(slop)
        self._queues: dict[Hashable, deque[tuple[float, Any]]] = {
            k: deque(maxlen=queue_size) for k in self.keys
        }
        self.dropped = 0

    def add(
        self, key: Hashable, stamp: float, item: Any
    ) -> tuple[float, dict[Hashable, Any]] | None:
        """Add ``item`` stamped ``stamp`` (s) to stream ``key``.

        Returns:
            ``(stamp, {key: item})`` when a complete set formed (``stamp`` is the stamp of
            the item just added), else None.
        """
        if key not in self._queues:
            raise KeyError(f"unknown stream {key!r}; streams are {list(self.keys)}")
        partners: dict[Hashable, int] = {}
        for other in self.keys:
            if other == key:
                continue
            queue = self._queues[other]
            best = min(range(len(queue)), key=lambda i: abs(queue[i][0] - stamp), default=None)
            if best is None or abs(queue[best][0] - stamp) > self.slop:
                self._wait(key, stamp, item)
                return None
            partners[other] = best
        out: dict[Hashable, Any] = {key: item}
        for other, idx in partners.items():
            queue = self._queues[other]
            out[other] = queue[idx][1]
            for _ in range(idx + 1):
                queue.popleft()
        own = self._queues[key]
        while own and own[0][0] <= stamp:
            own.popleft()
        return stamp, out

    def _wait(self, key: Hashable, stamp: float, item: Any) -> None:
        """Queue ``item`` in stamp order; the oldest one falls out of a full queue."""
        queue = self._queues[key]
        if len(queue) == queue.maxlen:
            queue.popleft()
            self.dropped += 1
        pos = len(queue)
        while pos > 0 and queue[pos - 1][0] > stamp:
            pos -= 1
        queue.insert(pos, (stamp, item))

    def clear(self) -> None:
        """Forget every waiting item."""
        for q in self._queues.values():
            q.clear()
