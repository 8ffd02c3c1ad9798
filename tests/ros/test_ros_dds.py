"""The nodes as separate processes over real DDS (loopback only, one domain per test).

Each test picks its own ROS_DOMAIN_ID, sets ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST,
waits with time limits, and stops every process group it started.
"""

from __future__ import annotations

import json
import os
import random
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

pytest.importorskip("rclpy", reason="ROS 2 wheels not installed")
pytestmark = [pytest.mark.ros, pytest.mark.timeout(120)]

import rclpy  # noqa: E402
import ros_synthetic as syn  # noqa: E402
from geometry_msgs.msg import PoseArray  # noqa: E402
from nav_msgs.msg import OccupancyGrid  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from sensor_msgs.msg import Image, PointCloud2, PointField  # noqa: E402
from std_msgs.msg import String  # noqa: E402

from coopmap.io.pointcloud2 import array_to_pointcloud2  # noqa: E402
from coopmap.mapping.builder import MapBuilder  # noqa: E402
from coopmap.mapping.instances import RobotFrame  # noqa: E402
from coopmap.mapping.static_map import StaticMap  # noqa: E402
from coopmap.ros import qos  # noqa: E402
from coopmap.ros.bag import BagWriter, merge_bags, read_robot_frames  # noqa: E402
from coopmap.ros.convert import (  # noqa: E402
    class_map_to_image,
    detections_to_pose_array,
    grid_to_occupancy,
    image_to_class_map,
    pose2d_to_pose_stamped,
    pose_array_to_detections,
    stamp_to_sec,
)
from coopmap.ros.launch import ProcessGroup, ProcessSpec, node_command, system_processes  # noqa: E402
from coopmap.ros.player_node import save_ticks  # noqa: E402


class Probe:
    """A test node in its own rclpy context: subscribe, keep the messages, wait for them."""

    def __init__(self, domain_id: int) -> None:
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.node = rclpy.create_node("probe", context=self.context)
        self.executor = rclpy.executors.SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.got: dict[str, list[Any]] = {}

    def listen(self, msg_type: Any, topic: str, profile: Any = qos.RELIABLE) -> list[Any]:
        box = self.got.setdefault(topic, [])
        self.node.create_subscription(msg_type, topic, box.append, profile)
        return box

    def spin_until(self, predicate: Callable[[], bool], timeout: float, what: str) -> None:
        t_end = time.monotonic() + timeout
        while time.monotonic() < t_end:
            self.executor.spin_once(timeout_sec=0.05)
            if predicate():
                return
        raise AssertionError(f"timed out after {timeout} s waiting for {what}")

    def spin_while_progressing(
        self,
        predicate: Callable[[], bool],
        progress: Callable[[], object],
        stall: float,
        what: str,
        cap: float = 600.0,
    ) -> None:
        """Spin until ``predicate``; fail only after ``stall`` s without ``progress`` changing.

        On a loaded machine the system is slow but moving: the deadline follows the
        progress (e.g. the stamp of the newest map), never a fixed wall time; ``cap`` bounds
        the whole wait.
        """
        t0 = time.monotonic()
        last, t_last = progress(), t0
        while time.monotonic() - t0 < cap:
            self.executor.spin_once(timeout_sec=0.05)
            if predicate():
                return
            now = progress()
            if now != last:
                last, t_last = now, time.monotonic()
            elif time.monotonic() - t_last > stall:
                raise AssertionError(f"no progress for {stall} s waiting for {what} (at {last})")
        raise AssertionError(f"gave up after {cap} s waiting for {what} (at {last})")

    def spin_for(self, seconds: float) -> None:
        t_end = time.monotonic() + seconds
        while time.monotonic() < t_end:
            self.executor.spin_once(timeout_sec=0.05)

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)


@pytest.fixture
def domain(monkeypatch: pytest.MonkeyPatch) -> Iterator[dict[str, str]]:
    """A fresh ROS domain on loopback for this test (environment for the children too)."""
    domain_id = random.Random(os.getpid() ^ time.time_ns()).randint(100, 200)
    env = {"ROS_DOMAIN_ID": str(domain_id), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    for k, v in env.items():
        monkeypatch.setenv(k, v)
    yield env


@pytest.fixture(scope="module")
def paper1(tmp_path_factory: pytest.TempPathFactory) -> tuple[list[str], list[Any], Path, Path]:
    """One second of the paper's scenario 1: robots, ticks (scans + oracle), tick file, hall."""
    from coopmap.ros.player_node import scenario_static_map, scenario_ticks

    out = tmp_path_factory.mktemp("paper1")
    robots, dt, ticks = scenario_ticks("paper1", duration=1.0, oracle=True)
    frames = list(ticks)
    hall = scenario_static_map("paper1")
    hall.save(out / "hall.yaml")
    return (
        robots,
        frames,
        save_ticks(out / "ticks.npz", robots, dt, frames, hall),
        out / "hall.yaml",
    )


def _fuse(hall: Path, frames_per_tick: list[list[RobotFrame]]) -> MapBuilder:
    """What the core computes: the frames of each tick submitted, then one step."""
    builder = MapBuilder(StaticMap.from_yaml(hall))
    for frames in frames_per_tick:
        for f in frames:
            builder.submit(f)
        builder.step(frames[0].stamp)
    return builder


def test_end_to_end_player_detectors_mapper_gives_the_core_map(
    tmp_path: Path, domain: dict[str, str], paper1: tuple[list[str], list[Any], Path, Path]
) -> None:
    """Player -> 3 oracle detector nodes -> map builder on paper1, and a recorder."""
    robots, ticks, ticks_file, hall = paper1
    *nodes, player = system_processes(
        robots,
        str(ticks_file),
        "oracle",
        static_map=str(hall),
        extra_mapper={"max_wait": 3.0},
        extra_player={"start_delay": 0.5},
    )
    topics = [f"/{r}/{k}" for r in robots for k in ("detections", "segmentation")]
    recorder = ProcessSpec(
        "recorder",
        [sys.executable, "-m", "coopmap", "bag", "record", str(tmp_path / "bag"), *topics],
    )
    probe = Probe(int(domain["ROS_DOMAIN_ID"]))
    maps = probe.listen(OccupancyGrid, "/map", qos.LATCHED)
    status = probe.listen(String, "/robot_status")
    dets = probe.listen(PoseArray, f"/{robots[1]}/detections")
    node = probe.node
    try:
        with ProcessGroup([*nodes, recorder], log_dir=tmp_path / "logs") as group:
            group.start(domain)
            probe.spin_until(  # map builder and recorder listen to every detector
                lambda: all(node.count_subscribers(t) >= 2 for t in topics), 60, "the graph"
            )
            with ProcessGroup([player], log_dir=tmp_path / "logs") as playing:
                playing.start(domain)
                probe.spin_until(
                    lambda: playing.poll()["scenario_player"] is not None, 60, "the player to end"
                )
                assert playing.poll()["scenario_player"] == 0
            last = ticks[-1].stamp
            # the map builder keeps publishing; wait for a map stepped to the last tick, for
            # as long as the maps' stamps keep advancing (a loaded machine is slow, not stuck)
            probe.spin_while_progressing(
                lambda: bool(maps) and stamp_to_sec(maps[-1].header.stamp) >= last - 1e-6,
                lambda: stamp_to_sec(maps[-1].header.stamp) if maps else None,
                60.0,
                "the last map",
            )
            probe.spin_for(0.5)
            n = len(maps)
            probe.spin_until(
                lambda: len(maps) >= n + 3, 20, "more maps while the robots are silent"
            )
            assert all(code is None for code in group.poll().values()), "a node died"
        assert group.poll()["recorder"] == 0
        live = _fuse(
            hall,
            [
                [RobotFrame(r, t.stamp, t.robots[r].pose, *t.robots[r].oracle) for r in robots]
                for t in ticks
            ],
        )
        reference = live.render("occupancy")
        occupancy, resolution, origin = grid_to_occupancy(maps[-1])
        smap = StaticMap.from_yaml(hall)
        assert resolution == pytest.approx(smap.resolution) and origin == smap.origin[:2]
        assert maps[-1].header.frame_id == "map"
        assert ((reference == 100) & (smap.occupancy != 100)).sum() > 100  # objects are mapped
        np.testing.assert_array_equal(occupancy, reference)
        # every detection forwarded carries its tick's stamp and the cloud's frame
        assert [round(stamp_to_sec(d.header.stamp), 6) for d in dets] == [
            round(t.stamp, 6) for t in ticks
        ]
        assert {d.header.frame_id for d in dets} == {f"{robots[1]}/sensor"}
        assert json.loads(status[-1].data) == dict.fromkeys(robots, "ok")
        # the recorded bag holds every frame; replayed into the core it gives the same map
        frames = read_robot_frames(tmp_path / "bag")
        assert len(frames) == len(robots) * len(ticks)
        by_stamp: dict[float, list[RobotFrame]] = {}
        for f in sorted(frames, key=lambda f: (f.stamp, f.robot)):
            by_stamp.setdefault(f.stamp, []).append(f)
        replayed = _fuse(hall, list(by_stamp.values()))
        np.testing.assert_array_equal(replayed.render("occupancy"), reference)
        assert [i.id for i in replayed.instances] == [i.id for i in live.instances]
    finally:
        probe.close()


def _cloud_without_z(stamp: float) -> PointCloud2:
    msg = array_to_pointcloud2(np.zeros((10, 4), np.float32), "r1/sensor", stamp)
    msg.fields = [f for f in msg.fields if f.name != "z"] + [
        PointField(name="q", offset=8, datatype=7, count=1)
    ]
    return msg


def test_malformed_messages_are_skipped_and_the_nodes_keep_running(
    tmp_path: Path, domain: dict[str, str]
) -> None:
    """A CNN detector (an untrained fast model) and the map builder get bad input, then good.

    The detector's answer to the good cloud is what the core's Detector gives in-process.
    """
    import torch

    from coopmap.detect import Detector
    from coopmap.model import build_model, save_checkpoint

    tick = syn.make_ticks(1)[0]
    rt = tick.robots["r1"]
    torch.manual_seed(1)
    save_checkpoint(tmp_path / "model.pt", build_model("fast"))
    params = {"source": "cnn", "weights": str(tmp_path / "model.pt"), "threads": 1}
    specs = [
        ProcessSpec("detector", node_command("detector", {**params, "score_threshold": 0.1}, "r1")),
        ProcessSpec(
            "mapper", node_command("mapper", {"robots": ["r1"], "segmentation_size": [80, 80]})
        ),
    ]
    probe = Probe(int(domain["ROS_DOMAIN_ID"]))
    node = probe.node
    pub_cloud = node.create_publisher(PointCloud2, "/r1/points", qos.SENSOR)
    pub_pose = node.create_publisher(
        type(pose2d_to_pose_stamped(rt.pose, 0.0)), "/r1/pose", qos.RELIABLE
    )
    pub_det = node.create_publisher(PoseArray, "/r1/detections", qos.RELIABLE)
    pub_seg = node.create_publisher(Image, "/r1/segmentation", qos.RELIABLE)
    dets = probe.listen(PoseArray, "/r1/detections")
    segs = probe.listen(Image, "/r1/segmentation")
    status = probe.listen(String, "/robot_status")
    try:
        with ProcessGroup(specs, log_dir=tmp_path / "logs") as group:
            group.start(domain)
            probe.spin_until(
                lambda: (
                    node.count_subscribers("/r1/points") > 0
                    and node.count_subscribers("/r1/segmentation") > 1
                ),
                40,
                "the nodes to start",
            )
            time.sleep(0.5)
            nan_points = rt.points.copy()
            nan_points[::2, 0] = np.nan
            bad_clouds = [
                _cloud_without_z(1.0),
                array_to_pointcloud2(np.zeros((0, 4), np.float32), "r1/sensor", 1.1),
            ]
            for cloud in [*bad_clouds, *bad_clouds]:
                stamp = stamp_to_sec(cloud.header.stamp)
                pub_pose.publish(pose2d_to_pose_stamped(rt.pose, stamp))
                pub_cloud.publish(cloud)
                probe.spin_for(0.2)
            # the map builder: a 10 x 10 class map and a PoseArray without the robot pose
            pub_det.publish(detections_to_pose_array(rt.pose, rt.oracle[0], 2.0, "r1/sensor"))
            pub_seg.publish(class_map_to_image(np.zeros((10, 10), np.uint8), 2.0, "r1/sensor"))
            empty = PoseArray()
            empty.header.stamp.sec = 3
            pub_det.publish(empty)
            pub_seg.publish(class_map_to_image(rt.oracle[1], 3.0, "r1/sensor"))
            # then a good cloud with NaN points: the detector answers with the cloud's stamp
            good = array_to_pointcloud2(nan_points, "r1/sensor", 5.0)
            pub_pose.publish(pose2d_to_pose_stamped(rt.pose, 5.0))
            pub_cloud.publish(good)
            probe.spin_until(
                lambda: any(stamp_to_sec(d.header.stamp) == 5.0 for d in dets),
                40,
                "the detector's answer",
            )
            out = next(d for d in dets if stamp_to_sec(d.header.stamp) == 5.0)
            _stamp, pose, boxes = pose_array_to_detections(out)
            assert (pose.x, pose.y) == (rt.pose.x, rt.pose.y) and out.header.frame_id == "r1/sensor"
            probe.spin_until(
                lambda: any(stamp_to_sec(s.header.stamp) == 5.0 for s in segs), 5, "its class map"
            )
            seg = next(s for s in segs if stamp_to_sec(s.header.stamp) == 5.0)
            torch.set_num_threads(1)
            core = Detector(tmp_path / "model.pt", score_threshold=0.1)(nan_points)
            np.testing.assert_array_equal(image_to_class_map(seg), core.segmentation)  # 80 x 80
            assert (core.segmentation == 255).any()  # the returns the head calls background
            assert len(boxes) == len(core.boxes) > 0
            np.testing.assert_array_equal(boxes.cls, core.boxes.cls)
            cols = [0, 1, 3, 4, 6]  # x, y, w, l, yaw travel in the PoseArray
            np.testing.assert_allclose(boxes.params[:, cols], core.boxes.params[:, cols], atol=1e-5)
            np.testing.assert_allclose(boxes.score, core.boxes.score, atol=1e-6)
            # the good frame of the detector reached the map builder, the bad ones did not
            probe.spin_until(
                lambda: status and "r1" in json.loads(status[-1].data), 5, "r1 in the status"
            )
            assert all(code is None for code in group.poll().values()), "a node died"
        logs = {p.stem: p.read_text() for p in (tmp_path / "logs").glob("*.log")}
        det_log, map_log = logs["detector"], logs["mapper"]
        assert det_log.count("has no z field") == 1  # logged once per kind
        assert det_log.count("skipping an empty point cloud") == 1
        assert det_log.count("non-finite points") == 1
        assert "must be 80 x 80, got 10 x 10" in map_log
        assert "poses[0] must be the robot" in map_log
    finally:
        probe.close()


def test_launch_stops_every_process_and_a_restarted_detector_rejoins(
    tmp_path: Path, domain: dict[str, str]
) -> None:
    ticks = syn.make_ticks(150)
    ticks_file = save_ticks(tmp_path / "ticks.npz", syn.ROBOTS, 0.1, ticks)
    specs = system_processes(
        syn.ROBOTS, str(ticks_file), "oracle", extra_mapper={"map_origin": [-5.0, -5.0]}
    )
    probe = Probe(int(domain["ROS_DOMAIN_ID"]))
    status = probe.listen(String, "/robot_status")
    dets = probe.listen(PoseArray, "/r3/detections")
    try:
        group = ProcessGroup(specs, log_dir=tmp_path / "logs", grace=3.0).start(domain)
        try:
            probe.spin_until(lambda: len(dets) >= 5, 40, "r3's detections")
            probe.spin_until(
                lambda: status and json.loads(status[-1].data) == dict.fromkeys(syn.ROBOTS, "ok"),
                20,
                "every robot reporting to the map builder",
            )
            group.kill("r3/detector")
            probe.spin_until(
                lambda: status and json.loads(status[-1].data).get("r3") == "stale", 10, "r3 stale"
            )
            assert json.loads(status[-1].data)["r1"] == "ok"
            n = len(dets)
            group.restart("r3/detector", domain)
            probe.spin_until(lambda: len(dets) > n + 3, 40, "r3's detections after its restart")
            probe.spin_until(
                lambda: json.loads(status[-1].data).get("r3") == "ok", 5, "r3 ok again"
            )
        finally:
            pids = [p.pid for p in group.procs.values()]
            codes = group.stop()
        assert all(c is not None for c in codes.values())
        for pid in pids:  # no process (group) is left behind
            with pytest.raises(ProcessLookupError):
                os.killpg(pid, 0)
    finally:
        probe.close()


def test_bag_play_publishes_with_the_original_stamps_and_clock(
    tmp_path: Path, domain: dict[str, str]
) -> None:
    ticks = syn.make_ticks(10)
    with BagWriter(tmp_path / "in", "sqlite3") as w:
        for t in ticks:
            rt = t.robots["r1"]
            w.write_clock(t.stamp)
            w.write_frame("r1", t.stamp, rt.pose, *rt.oracle)
    probe = Probe(int(domain["ROS_DOMAIN_ID"]))
    dets = probe.listen(PoseArray, "/r1/detections")
    clock = probe.listen(Clock, "/clock", qos.CLOCK)
    cmd = f"bag play {tmp_path / 'in'} --rate 2 --delay 0.5 --wait-for /r1/detections --wait-for /clock"
    play = ProcessSpec("play", [sys.executable, "-m", "coopmap", *cmd.split()])
    try:
        with ProcessGroup([play], log_dir=tmp_path / "logs") as group:
            group.start(domain)
            probe.spin_until(lambda: group.poll()["play"] is not None, 40, "the end of the bag")
            probe.spin_for(0.3)
        assert group.poll()["play"] == 0
        assert "published 40 messages" in (tmp_path / "logs" / "play.log").read_text()
        assert [stamp_to_sec(d.header.stamp) for d in dets] == pytest.approx(
            [t.stamp for t in ticks]
        )
        _stamp, _pose, boxes = pose_array_to_detections(dets[3])
        np.testing.assert_allclose(boxes.xy, ticks[3].robots["r1"].oracle[0].xy)
        assert stamp_to_sec(clock[-1].clock) == pytest.approx(ticks[-1].stamp)
    finally:
        probe.close()


def test_per_robot_bags_merged_and_replayed_into_the_map_builder_give_the_live_map(
    tmp_path: Path, domain: dict[str, str], paper1: tuple[list[str], list[Any], Path, Path]
) -> None:
    """The paper's workflow: one bag per robot, merged, played (with /clock) into the node."""
    robots, ticks, _ticks_file, hall = paper1
    for r in robots:
        with BagWriter(tmp_path / r) as w:
            for t in ticks:
                w.write_clock(t.stamp)
                w.write_frame(r, t.stamp, t.robots[r].pose, *t.robots[r].oracle)
    merge_bags([tmp_path / r for r in robots], tmp_path / "merged", "sqlite3")
    mapper = ProcessSpec(
        "mapper",
        node_command(
            "mapper",
            {"robots": robots, "static_map": str(hall), "use_sim_time": True, "max_wait": 3.0},
        ),
    )
    cmd = f"bag play {tmp_path / 'merged'} --clock --delay 0.5"
    cmd += "".join(f" --wait-for /{r}/detections --wait-for /{r}/segmentation" for r in robots)
    play = ProcessSpec("play", [sys.executable, "-m", "coopmap", *cmd.split()])
    probe = Probe(int(domain["ROS_DOMAIN_ID"]))
    maps = probe.listen(OccupancyGrid, "/map", qos.LATCHED)
    try:
        with ProcessGroup([mapper, play], log_dir=tmp_path / "logs") as group:
            group.start(domain)
            probe.spin_until(lambda: group.poll()["play"] is not None, 60, "the end of the bag")
            probe.spin_until(
                lambda: maps and stamp_to_sec(maps[-1].header.stamp) >= ticks[-1].stamp - 1e-6,
                10,
                "the map of the last stamp",
            )
            probe.spin_for(0.5)
        frames = [
            [RobotFrame(r, t.stamp, t.robots[r].pose, *t.robots[r].oracle) for r in robots]
            for t in ticks
        ]
        np.testing.assert_array_equal(
            grid_to_occupancy(maps[-1])[0], _fuse(hall, frames).render("occupancy")
        )
    finally:
        probe.close()
