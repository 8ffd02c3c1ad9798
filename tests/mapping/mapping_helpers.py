"""Helpers of the map-builder tests: synthetic robot frames fed at 10 Hz."""

from __future__ import annotations

import numpy as np

from coopmap.boxes import Boxes
from coopmap.geometry import Pose2D
from coopmap.mapping.synthetic import synthetic_frame

# Two robots facing each other across a 10 m hall: r1 at x=0 looking +x, r2 at x=10
# looking -x; both see the strip 0 < x < 10, -5 < y - 3 < 5.
POSES = {"r1": Pose2D(0.0, 3.0, 0.0), "r2": Pose2D(10.0, 3.0, np.pi)}
# The same robots looking away from the strip: nothing in it is in any view.
AWAY = {"r1": Pose2D(0.0, 3.0, np.pi), "r2": Pose2D(10.0, 3.0, 0.0)}


def box(
    cls: int,
    x: float,
    y: float,
    yaw: float = 0.0,
    w: float = 0.6,
    l: float = 1.0,  # noqa: E741
    gid: int = 1,
    yaw_conf: float = 1.0,
) -> Boxes:
    """One map-frame box (ground-truth id ``gid``, direction confidence ``yaw_conf``)."""
    return Boxes([cls], [[x, y, 0.5, w, l, 1.0, yaw]], ids=[gid], frame="map", yaw_conf=[yaw_conf])


def feed(builder, objects_at, **kwargs):  # type: ignore[no-untyped-def]
    """Step ``builder`` at 10 Hz (:func:`feed_steps`, same arguments); returns the list
    of step times, once all steps are done."""
    return list(feed_steps(builder, objects_at, **kwargs))


def feed_steps(
    builder,
    objects_at,
    t0=0.0,
    t1=3.0,
    robots=("r1", "r2"),
    sigma_xy=0.0,
    sigma_yaw=0.0,
    seed=0,
    score=0.9,
    poses=None,
):  # type: ignore[no-untyped-def]
    """Step ``builder`` at 10 Hz from t0 to t1; ``objects_at(t)`` gives map-frame Boxes.

    Robot k's frame is stamped t + 0.01 k; ``poses`` (default :data:`POSES`) places
    the robots; yields each step's time after the step (the builder's state is that
    step's while the caller looks).
    """
    rng = np.random.default_rng(seed)
    poses = POSES if poses is None else poses
    for t in np.arange(t0, t1 - 1e-9, 0.1):
        for k, name in enumerate(robots):
            stamp = float(t) + 0.01 * k
            builder.submit(
                synthetic_frame(
                    name,
                    stamp,
                    poses[name],
                    objects_at(stamp),
                    rng=rng,
                    sigma_xy=sigma_xy,
                    sigma_yaw=sigma_yaw,
                    score=score,
                )
            )
        builder.step(float(t) + 0.05)
        yield float(t) + 0.05


def objects(builder):  # type: ignore[no-untyped-def]
    """The confirmed instances that are not reporting robots."""
    return [i for i in builder.instances if not i.is_robot]
