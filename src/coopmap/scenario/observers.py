"""Observers of a scenario run: what :func:`~coopmap.scenario.run_scenario` tells, tick by tick.

A run has no outputs of its own beyond its scores and files; everything else that watches
it (the GIF, the demo's rosbag2 recording, a live Foxglove view) is an observer: an object
with ``on_tick(event)`` (called once per tick, after the builder stepped and the scores
were taken) and ``on_finish(result)`` (called once, after the run's files are written).
Observers only read: nothing they do feeds back into the run, so a run scores the same
with or without them.

* :class:`GifSink` (here): ``run.gif``, the fused instance map every
  ``evaluation.gif_every`` ticks.
* :class:`coopmap.ros.bag_sink.BagSink`: the topics of the live system into a rosbag2.
* :class:`coopmap.ros.foxglove.FoxgloveSink`: the live Foxglove WebSocket view.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Protocol, runtime_checkable

import numpy as np

from coopmap.mapping import MapBuilder, RobotFrame, StaticMap, draw_labels, for_display

if TYPE_CHECKING:
    from coopmap.scenario.run import ScenarioResult
    from coopmap.scenario.world import World, WorldTick

__all__ = ["GIF_SCALE", "GifSink", "RunObserver", "TickEvent", "instance_picture"]

GIF_SCALE = 2
"""Display pixels per map cell in the GIF and the instance PNG."""


@dataclass(frozen=True)
class TickEvent:
    """What one tick of a run did (handed to :meth:`RunObserver.on_tick`).

    Attributes:
        world: the scenario's world (robots, sensor heights, static map, ``dt``).
        tick: the simulated tick: stamp, index, ground truth, every robot's scan.
        frames: the robots' frames submitted to the builder this tick (reported poses).
        builder: the map builder after this tick's steps.
        steps: the stamps (s) the builder stepped to this tick, in order (may be empty).
    """

    world: World
    tick: WorldTick
    frames: Sequence[RobotFrame]
    builder: MapBuilder
    steps: Sequence[float]


@runtime_checkable
class RunObserver(Protocol):
    """Watches a run (see the module docstring)."""

    def on_tick(self, event: TickEvent) -> None:
        """Called once per tick, after the builder stepped."""
        ...

    def on_finish(self, result: ScenarioResult) -> None:
        """Called once at the end, after the run's files are written
        (``result.out_dir`` is None when the run writes nothing)."""
        ...


def instance_picture(builder: MapBuilder, static_map: StaticMap) -> np.ndarray:
    """The fused instance map in display orientation, :data:`GIF_SCALE` pixels per cell,
    each instance's id (a robot's name) written beside it, "(lost)" after it where the
    instance is lost (a lost one that was moving is not painted, only its label marks
    where it was last seen): (H, W, 3) uint8."""
    img = for_display(builder.render("instance"))
    img = np.repeat(np.repeat(img, GIF_SCALE, axis=0), GIF_SCALE, axis=1)
    inst = builder.instances
    if inst:
        xy = np.array([[i.x, i.y] for i in inst])
        texts = [
            i.robot
            if i.is_robot and i.robot
            else f"{i.id}" + (" (lost)" if i.state == "lost" else "")
            for i in inst
        ]
        img = draw_labels(img, static_map, xy, texts, scale=GIF_SCALE)
    return img


class GifSink:
    """``run.gif``: the fused instance map with ids, axes in metres, a scale bar and the
    time, every ``every`` ticks (default the scenario's ``evaluation.gif_every``).

    Frames are kept in memory and written by :meth:`on_finish` into the run's folder
    (nothing is written when the run has none); the path lands in ``result.files``.
    """

    def __init__(self, every: int | None = None) -> None:
        self.every = every
        self.frames: list[np.ndarray] = []
        self.period = 0.0  # s between frames
        self.path: Path | None = None

    def on_tick(self, event: TickEvent) -> None:
        from coopmap.viz import map_picture, stamp_label

        every = self.every or event.world.config.evaluation.gif_every
        self.period = event.world.dt * every
        if event.tick.index % every:
            return
        smap = event.builder.static_map
        img = instance_picture(event.builder, smap)
        self.frames.append(
            map_picture(stamp_label(img, f"t = {event.tick.stamp:5.1f} s"), smap, "instance")
        )

    def on_finish(self, result: ScenarioResult) -> None:
        if result.out_dir is None or not self.frames:
            return
        import imageio.v3 as iio

        self.path = result.files["run.gif"] = result.out_dir / "run.gif"
        iio.imwrite(self.path, np.stack(self.frames), duration=int(1000 * self.period / 2), loop=0)
