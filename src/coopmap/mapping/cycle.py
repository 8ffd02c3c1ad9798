"""When frames are fused: the one cycle policy of the live node, the scenario run and
the demo (pure Python, no ROS).

:class:`CyclePolicy` decides which times the map builder steps to, from the frames
received so far:

* **approximate-time pairing** (:class:`StampSync`): a robot's two streams (detections
  and segmentation) are paired by stamp within ``cycle.slop`` s;
* **per-robot ordering**: a frame not newer than its robot's last received one is late
  (the builder drops what is older than what it already fused);
* **stamp watermark**: the builder steps to ``now`` held back to the oldest latest stamp
  of the robots still reporting, so every frame of one stamp is fused in the same step
  and in (stamp, robot) order whatever the order in which messages arrive; one step per
  frame stamp, so the map does not depend on how many stamps a late cycle catches up on;
* **stale robots**: a robot whose newest frame is more than ``cycle.max_wait`` s older
  than ``now`` no longer holds the others back; one that has not reported yet holds them
  at the first frame of the run for ``max_wait`` s (so the first stamp is fused with
  every robot); silent for ``cycle.stale_after`` s it is reported "stale".

Typical use (one cycle)::

    policy.received(frame.robot, frame.stamp); builder.submit(frame)   # per frame
    for t in policy.steps(now): builder.step(t)                         # per cycle
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Hashable, Iterable, Sequence
from typing import Any

from coopmap.mapping.config import CycleConfig

__all__ = ["CyclePolicy", "StampSync"]


class StampSync:
    """Pair items of ``keys`` streams whose stamps agree within ``slop`` seconds.

    Keeps a short queue per stream and emits a set (one item of every stream) as soon
    as the item just added has, in every other stream, a partner whose stamp lies within
    ``slop`` of its own; the closest partner is taken, and it and everything older are
    dropped from the queues. Streams at equal rates with equal stamps (a detector's
    PoseArray and Image) pair exactly; a faster stream (odometry) pairs its nearest item
    with each slow one.

    Args:
        keys: the stream names (e.g. ``("detections", "segmentation")``).
        slop: largest stamp difference in a set, s.
        queue_size: items kept per stream while they wait for partners.
    """

    def __init__(self, keys: Sequence[Hashable], slop: float = 0.05, queue_size: int = 10) -> None:
        if not slop >= 0:
            raise ValueError(f"slop must be >= 0 s, got {slop}")
        if len(set(keys)) != len(keys) or len(keys) < 2:
            raise ValueError(f"StampSync needs at least two distinct stream keys, got {list(keys)}")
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
            the item just added), else None. A non-finite stamp is dropped (counted).
        """
        if key not in self._queues:
            raise KeyError(f"unknown stream {key!r}; streams are {list(self.keys)}")
        if not math.isfinite(stamp):
            self.dropped += 1
            return None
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


class CyclePolicy:
    """The scheduling of the map builder's steps (see the module docstring).

    Args:
        robots: the robots expected to report (others are accepted as they come).
        config: slop, ``max_wait`` and ``stale_after``.
        streams: the stream names paired per robot (:meth:`pair`).
    """

    def __init__(
        self,
        robots: Iterable[str] = (),
        config: CycleConfig | None = None,
        streams: Sequence[str] = ("detections", "segmentation"),
    ) -> None:
        self.config = config or CycleConfig()
        self.robots: list[str] = list(dict.fromkeys(robots))
        self.streams = tuple(streams)
        self._syncs: dict[str, StampSync] = {}
        self.last_stamp: dict[str, float] = {}
        self.frames_in: dict[str, int] = dict.fromkeys(self.robots, 0)
        self.late: dict[str, int] = {}
        self.first_stamp: float | None = None
        self._pending: set[float] = set()
        self.last_step = -math.inf

    # input ----------------------------------------------------------------------------
    def pair(self, robot: str, stream: str, stamp: float, item: Any) -> dict[Hashable, Any] | None:
        """Approximate-time pairing of one robot's streams: the complete set
        ``{stream: item}`` once ``item`` has partners within ``slop``, else None."""
        sync = self._syncs.get(robot)
        if sync is None:
            sync = self._syncs[robot] = StampSync(self.streams, slop=self.config.slop)
        out = sync.add(stream, stamp, item)
        return None if out is None else out[1]

    def received(self, robot: str, stamp: float) -> bool:
        """Note a frame of ``robot`` stamped ``stamp`` handed to the builder.

        Returns:
            False when it is not newer than that robot's last frame (late or out of
            order: the builder drops it if it already fused a newer one).
        """
        if not math.isfinite(stamp):
            return False
        self.frames_in[robot] = self.frames_in.get(robot, 0) + 1
        if robot not in self.robots:
            self.robots.append(robot)
        last = self.last_stamp.get(robot, -math.inf)
        in_order = stamp > last
        if not in_order:
            self.late[robot] = self.late.get(robot, 0) + 1
        self.last_stamp[robot] = max(stamp, last)
        self.first_stamp = stamp if self.first_stamp is None else min(self.first_stamp, stamp)
        self._pending.add(stamp)
        return in_order

    # scheduling -----------------------------------------------------------------------
    def watermark(self, now: float) -> float:
        """The time the builder may step to: ``now``, held back to the oldest latest frame
        of the robots still reporting (see the module docstring); -inf before the first
        frame."""
        if self.first_stamp is None:
            return -math.inf
        wait = self.config.max_wait
        held = [t for t in self.last_stamp.values() if now - t <= wait]
        missing = any(r not in self.last_stamp for r in self.robots)
        if now - self.first_stamp <= wait and missing:
            held.append(self.first_stamp - 1e-9)
        return min([now, *held])

    def steps(self, now: float, advance: bool = True) -> list[float]:
        """The times to step the builder to this cycle, in order: every pending frame
        stamp up to the watermark, then (with ``advance``) the watermark itself."""
        to = self.watermark(now)
        due = sorted(t for t in self._pending if t <= to)
        self._pending.difference_update(due)
        out = [t for t in due if t > self.last_step or not math.isfinite(self.last_step)]
        first = self.first_stamp if self.first_stamp is not None else math.inf
        if advance and first <= to < math.inf and to > max([self.last_step, *out]):
            out.append(to)
        if out:
            self.last_step = max(self.last_step, out[-1])
        return out

    def status(self, now: float) -> dict[str, str]:
        """Per robot: "ok", "stale" (silent ``stale_after`` s) or "waiting" (nothing yet)."""
        out = {}
        for r in self.robots:
            last = self.last_stamp.get(r)
            if last is None:
                out[r] = "waiting"
            else:
                out[r] = "stale" if now - last > self.config.stale_after else "ok"
        return out
