"""ROS 2 integration: thin nodes around the core, bags, launch.

Modules: :mod:`~coopmap.ros.convert` (messages <-> core types, the paper's encodings),
:mod:`~coopmap.ros.sync` (approximate-time pairing), :mod:`~coopmap.ros.qos` (profiles),
:mod:`~coopmap.ros.detector_node`, :mod:`~coopmap.ros.mapper_node`,
:mod:`~coopmap.ros.player_node` (the nodes), :mod:`~coopmap.ros.launch` (one process per
node), :mod:`~coopmap.ros.bag` (rosbag2 write / read / merge with rosbags, no ROS graph),
:mod:`~coopmap.ros.bag_nodes` (record and play nodes).

This package imports rclpy and the message packages (the ``[ros]`` extra); the core
never does. The nodes only convert messages and call the core.
"""

from __future__ import annotations

from typing import Any

__all__ = ["ros_available", "spin_node"]


def ros_available() -> bool:
    """Whether rclpy and the message packages import."""
    try:
        import rclpy  # noqa: F401
        import sensor_msgs.msg  # noqa: F401
    except ImportError:
        return False
    return True


def spin_node(node_class: Any, args: list[str] | None = None, **kwargs: Any) -> None:
    """Init rclpy with ``args`` (ROS arguments), spin one node until Ctrl-C / SIGTERM, clean up.

    A node with a ``finished()`` method is spun until it returns True.
    """
    import rclpy
    from rclpy.executors import ExternalShutdownException

    rclpy.init(args=args)
    node = None
    try:
        node = node_class(**kwargs)
        finished = getattr(node, "finished", lambda: False)
        while rclpy.ok() and not finished():
            rclpy.spin_once(node, timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
