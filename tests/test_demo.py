"""The demo end to end on a short run (1 s of paper1, 3 test scans, an untrained fast
network): every output exists, the report's images exist and decode, the bag holds every
topic; missing inputs fail with clear messages."""

from __future__ import annotations

import base64
import re
from pathlib import Path

import pytest
import torch

from coopmap.demo import BAG_NAME, DemoConfig, run_demo
from coopmap.errors import CoopmapError, ModelError
from coopmap.report import Figure, Figures, Pair, Paragraph, Report, Section, Table

ROBOTS = ("kairos_1", "kairos_2", "kairos_3")


@pytest.fixture(scope="module")
def random_weights(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from coopmap.model import build_model, save_checkpoint

    torch.manual_seed(0)
    path = tmp_path_factory.mktemp("model") / "random_fast.pt"
    save_checkpoint(path, build_model("fast").eval(), preset="fast", epoch=0)
    return path


@pytest.fixture(scope="module")
def demo(tmp_path_factory: pytest.TempPathFactory, random_weights: Path):
    out = tmp_path_factory.mktemp("demo_out")
    cfg = DemoConfig(duration=1.0, samples=3, snapshot_time=0.5, points_every=2)
    return run_demo(out, cfg, weights=random_weights, progress=False), out


def test_demo_writes_every_output(demo) -> None:
    result, out = demo
    names = [
        "report.md",
        "report.html",
        "map_instance.png",
        "map_semantic.png",
        "map_occupancy.png",
        "map_semantic_gt.png",
        "instances.csv",
        "run.gif",
        "real_xt32.png",
        "scenario/metrics.json",
        "scenario/tracks.csv",
        "evaluation/metrics.json",
        *[f"frame_{r}.png" for r in ROBOTS],
    ]
    for name in names:
        assert (out / name).is_file() and (out / name).stat().st_size > 0, name
    header = (out / "instances.csv").read_text().splitlines()[0]
    assert header.startswith("id,class,class_id,x,y,yaw")
    assert result.evaluation.n_samples == 3
    assert result.scenario.metrics["ticks"] == 10
    assert set(result.stages) == {
        "pointcloud2_to_array",
        "filtering",
        "bev",
        "prediction",
        "aggregation",
    }
    assert result.stages["prediction"] > 0


def test_report_html_is_self_contained_and_its_images_exist(demo) -> None:
    _, out = demo
    page = (out / "report.html").read_text()
    for title in ("Table 1", "Table 3", "Table 4", "Per-robot detector frames", "XT-32"):
        assert title in page
    imgs = re.findall(r'<img src="([^"]+)"[^>]*data-file="([^"]+)"', page)
    files = {f for _, f in imgs}
    assert {"map_instance.png", "map_semantic.png", "map_occupancy.png", "run.gif"} <= files
    assert {f"frame_{r}.png" for r in ROBOTS} | {"real_xt32.png"} <= files
    for src, name in imgs:
        assert (out / name).is_file(), name
        head, data = src.split(",", 1)
        assert head.startswith("data:image/"), f"{name} is not embedded"
        raw = base64.b64decode(data)
        assert raw == (out / name).read_bytes()
    for ref in re.findall(r"!\[[^]]*\]\(([^)]+)\)", (out / "report.md").read_text()):
        assert (out / ref).is_file(), ref


def test_report_tables_put_our_figures_beside_the_papers(demo) -> None:
    _, out = demo
    md = (out / "report.md").read_text()
    # Table 1: person row, paper's precision 61.12 %; Table 4: the paper's prediction 0.0406 s
    assert re.search(r"\| 0: Person \| [\d.]+ \(61\.12\)", md)  # label-file ids
    assert re.search(r"Prediction \(network \+ decoding\) \| [\d.]+ \(0\.0406\)", md)
    assert re.search(r"\| \*\*Total\*\* \| \*\*[\d.]+ \(84\.55\)", md)  # Table 3 precision


def test_demo_bag_holds_every_topic(demo) -> None:
    pytest.importorskip("rclpy")
    from coopmap.ros.bag import bag_info

    result, out = demo
    assert result.ros
    bag = out / BAG_NAME
    mcap = next(bag.glob("*.mcap"))
    assert mcap.read_bytes()[:8] == b"\x89MCAP0\r\n"
    topics = bag_info(bag)["topics"]
    want = {
        "/map": "nav_msgs/msg/OccupancyGrid",
        "/map_semantic": "sensor_msgs/msg/Image",
        "/map_instance": "sensor_msgs/msg/Image",
        "/tracks": "visualization_msgs/msg/MarkerArray",
        "/tf": "tf2_msgs/msg/TFMessage",
    }
    for r in ROBOTS:
        want |= {
            f"/{r}/points": "sensor_msgs/msg/PointCloud2",
            f"/{r}/pose": "geometry_msgs/msg/PoseStamped",
            f"/{r}/detections": "geometry_msgs/msg/PoseArray",
            f"/{r}/segmentation": "sensor_msgs/msg/Image",
            f"/{r}/markers": "visualization_msgs/msg/MarkerArray",
        }
    for topic, msgtype in want.items():
        assert topics[topic]["type"] == msgtype, topic
    assert topics["/kairos_1/detections"]["count"] == 10
    assert topics["/kairos_1/points"]["count"] == 5  # every 2nd tick
    assert topics["/map"]["count"] == 10


def test_bag_map_is_the_scored_map(demo) -> None:
    """The map builder node's side of the bag, fed by decoded messages, ends in the same
    map as the builder that run_scenario scored."""
    pytest.importorskip("rclpy")
    import numpy as np
    from nav_msgs.msg import OccupancyGrid
    from rclpy.serialization import deserialize_message

    from coopmap.ros.bag import read_bag
    from coopmap.ros.convert import grid_to_occupancy

    result, out = demo
    last = list(read_bag(out / BAG_NAME, ["/map"]))[-1]
    occupancy, resolution, _ = grid_to_occupancy(deserialize_message(last.data, OccupancyGrid))
    builder = result.scenario.builder
    assert resolution == pytest.approx(builder.static_map.resolution)
    np.testing.assert_array_equal(occupancy, builder.render("occupancy"))
    assert {-1, 0, 100} <= set(np.unique(occupancy).tolist())  # the static map's unknown kept


def test_bag_markers_are_labelled_boxes(demo) -> None:
    """/<robot>/markers is the viewable encoding: a CUBE per box and a TEXT label each."""
    pytest.importorskip("rclpy")
    from rclpy.serialization import deserialize_message
    from visualization_msgs.msg import Marker, MarkerArray

    from coopmap.ros.bag import read_bag

    _, out = demo
    for m in read_bag(out / BAG_NAME, ["/kairos_1/markers"]):
        markers = deserialize_message(m.data, MarkerArray).markers
        cubes = [k for k in markers if k.type == Marker.CUBE]
        texts = [k for k in markers if k.type == Marker.TEXT_VIEW_FACING]
        assert len(cubes) == len(texts) and all(t.text for t in texts)


def test_missing_model_fails_clearly(tmp_path: Path) -> None:
    with pytest.raises(ModelError, match=r"model file .*nope\.pt does not exist"):
        run_demo(tmp_path / "out", DemoConfig(), weights=tmp_path / "nope.pt")


def test_ros_without_wheels_fails_clearly(
    tmp_path: Path, random_weights: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import coopmap.ros

    monkeypatch.setattr(coopmap.ros, "ros_available", lambda: False)
    with pytest.raises(CoopmapError, match=r"ROS 2 wheels .* not installed.*--no-ros"):
        run_demo(tmp_path / "out", DemoConfig(), weights=random_weights, ros=True)


def test_without_wheels_the_core_runs_in_process_and_says_so(
    random_weights: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import coopmap.ros
    from coopmap.demo import _check

    monkeypatch.setattr(coopmap.ros, "ros_available", lambda: False)
    _, _, use_ros, notes = _check(random_weights, None, DemoConfig())
    assert not use_ros
    assert len(notes) == 1 and "ROS 2 wheels are not installed" in notes[0]


def test_cli_prints_a_missing_model_without_traceback(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from coopmap.cli import main

    with pytest.raises(SystemExit) as exit_info:
        main(["demo", "--out", str(tmp_path), "--weights", str(tmp_path / "none.pt")])
    assert exit_info.value.code == 2
    err = " ".join(capsys.readouterr().err.split())  # rich wraps long lines
    assert "none.pt does not exist" in err and "Traceback" not in err


def test_report_document_renders_pairs_and_figures(tmp_path: Path) -> None:
    (tmp_path / "a.png").write_bytes(b"\x89PNG\r\n\x1a\nfake")
    report = Report(
        "t",
        "lead with `code`",
        [
            Section(
                "s",
                [
                    Paragraph("**bold** text"),
                    Table(["k", "v"], [["x", Pair("1.00", "2.00")]], emphasis=(0,)),
                    Figures([Figure("a.png", "cap")]),
                ],
            )
        ],
    )
    md = report.to_markdown()
    assert "| **x** | **1.00 (2.00)** |" in md and "![cap](a.png)" in md
    page = report.to_html(tmp_path)
    assert '<span class="paper">2.00</span>' in page and "<code>code</code>" in page
    assert "data:image/png;base64," + base64.b64encode(b"\x89PNG\r\n\x1a\nfake").decode() in page
