"""Bags with rosbags: write core outputs, merge per-robot bags, replay into the builder."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("rclpy", reason="ROS 2 wheels not installed")
pytestmark = pytest.mark.ros

import ros_synthetic as syn  # noqa: E402

from coopmap.errors import BagError  # noqa: E402
from coopmap.mapping.builder import MapBuilder  # noqa: E402
from coopmap.mapping.instances import RobotFrame  # noqa: E402
from coopmap.mapping.static_map import StaticMap  # noqa: E402
from coopmap.ros import bag  # noqa: E402
from coopmap.ros.player_node import load_ticks, save_ticks  # noqa: E402


def _frames(ticks: list, robot: str) -> list[RobotFrame]:
    return [
        RobotFrame(
            robot,
            t.stamp,
            t.robots[robot].pose,
            t.robots[robot].oracle[0],
            t.robots[robot].oracle[1],
        )
        for t in ticks
    ]


def _build(frames_per_tick: list[list[RobotFrame]]) -> MapBuilder:
    builder = MapBuilder(StaticMap.empty(14.0, 14.0, origin=(-2.0, -4.0)))
    for frames in frames_per_tick:
        for f in frames:
            builder.submit(f)
        builder.step(max(f.stamp for f in frames))
    return builder


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_record_merge_replay_gives_the_live_map(tmp_path, storage) -> None:
    ticks = syn.make_ticks(12)
    live = _build([[f for r in syn.ROBOTS for f in _frames([t], r)] for t in ticks])
    # the paper's workflow: each robot's run recorded separately, then merged
    paths = []
    for r in syn.ROBOTS:
        with bag.BagWriter(tmp_path / r, storage) as w:
            for f in _frames(ticks, r):
                w.write_cloud(r, f.stamp, ticks[0].robots[r].points[:50])
                w.write_frame(r, f.stamp, f.pose, f.detections, f.class_map)
        paths.append(tmp_path / r)
    n = bag.merge_bags(paths, tmp_path / "merged", storage)
    info = bag.bag_info(tmp_path / "merged")
    assert n == info["messages"] == 3 * 12 * 4
    assert info["topics"]["/r2/detections"] == {"type": "geometry_msgs/msg/PoseArray", "count": 12}
    stamps = [m.timestamp for m in bag.read_bag(tmp_path / "merged")]
    assert stamps == sorted(stamps)
    frames = bag.read_robot_frames(tmp_path / "merged")
    assert len(frames) == 36 and sorted({f.robot for f in frames}) == syn.ROBOTS
    by_tick: dict[float, list[RobotFrame]] = {}
    for f in frames:
        by_tick.setdefault(round(f.stamp, 6), []).append(f)
    replayed = _build(list(by_tick.values()))
    np.testing.assert_array_equal(replayed.render("occupancy"), live.render("occupancy"))
    np.testing.assert_array_equal(replayed.semantic_grid(), live.semantic_grid())
    assert [(i.id, i.cls) for i in replayed.instances] == [(i.id, i.cls) for i in live.instances]
    assert (live.render("occupancy") == 100).sum() > 100  # the objects are on the map


def test_bag_errors(tmp_path) -> None:
    with pytest.raises(BagError, match="not a rosbag2 bag"):
        bag.bag_info(tmp_path)
    with bag.BagWriter(tmp_path / "a") as w:
        w.write_clock(1.0)
    with pytest.raises(BagError, match="exists already"):
        bag.BagWriter(tmp_path / "a")
    with pytest.raises(BagError, match="unknown bag storage 'rosbag'"):
        bag.BagWriter(tmp_path / "b", "rosbag")
    from std_msgs.msg import String

    with bag.BagWriter(tmp_path / "c") as w:
        w.write("/clock", String(data="x"), 1.0)
    with pytest.raises(
        BagError, match=r"topic /clock is rosgraph_msgs/msg/Clock in .* but std_msgs/msg/String"
    ):
        bag.merge_bags([tmp_path / "a", tmp_path / "c"], tmp_path / "m")


def test_tick_file_round_trip(tmp_path) -> None:
    ticks = syn.make_ticks(3)
    robots, dt, back = load_ticks(save_ticks(tmp_path / "t.npz", syn.ROBOTS, 0.1, ticks))
    back = list(back)
    assert robots == syn.ROBOTS and dt == 0.1 and len(back) == 3
    a, b = ticks[2].robots["r3"], back[2].robots["r3"]
    np.testing.assert_array_equal(a.points, b.points)
    np.testing.assert_array_equal(a.oracle[1], b.oracle[1])
    np.testing.assert_allclose(a.oracle[0].params, b.oracle[0].params)
    assert a.pose == b.pose and back[2].stamp == ticks[2].stamp


def test_bag_scans_and_detect_on_a_bag(tmp_path) -> None:
    import torch
    from typer.testing import CliRunner

    from coopmap.cli import app
    from coopmap.model import build_model, save_checkpoint

    ticks = syn.make_ticks(3)
    with bag.BagWriter(tmp_path / "scans", "sqlite3") as w:
        for t in ticks:
            w.write_cloud("r1", t.stamp, t.robots["r1"].points)
            w.write_pose("r1", t.stamp, t.robots["r1"].pose)
    scans = list(bag.bag_scans(tmp_path / "scans"))
    assert [name.split("_")[0] for name, _ in scans] == ["000000", "000001", "000002"]
    np.testing.assert_array_equal(scans[1][1], ticks[1].robots["r1"].points)
    with pytest.raises(BagError, match="no PointCloud2 topic '/r1/pose'"):
        next(bag.bag_scans(tmp_path / "scans", "/r1/pose"))
    torch.manual_seed(0)
    torch.set_num_threads(1)  # the CLI's detector runs in this process
    save_checkpoint(tmp_path / "random.pt", build_model("fast"))
    result = CliRunner().invoke(
        app,
        [
            "detect",
            "--bag",
            str(tmp_path / "scans"),
            "--topic",
            "r1/points",
            "--weights",
            str(tmp_path / "random.pt"),
            "--out",
            str(tmp_path / "out"),
            "--no-png",
        ],
    )
    assert result.exit_code == 0, result.output
    assert len(list((tmp_path / "out").glob("*.txt"))) == 3
