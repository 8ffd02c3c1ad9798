"""End to end: a short paper1 run with the oracle writes every output with sane metrics;
an object that leaves every robot's view for more than 3 s keeps its id."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest

from coopmap.config import config_from_dict
from coopmap.mapping import StaticMap
from coopmap.scenario import (
    GifSink,
    OracleConfig,
    World,
    load_scenario_config,
    make_source,
    run_scenario,
)
from coopmap.scenario.config import ScenarioConfig
from coopmap.scenario.run import OUTPUT_FILES


@pytest.fixture(scope="module")
def paper1_run(tmp_path_factory: pytest.TempPathFactory, light_lidar: str):
    cfg = load_scenario_config("paper1")
    cfg = cfg.model_copy(
        update={"robots": [r.model_copy(update={"lidar": light_lidar}) for r in cfg.robots]}
    )
    out = tmp_path_factory.mktemp("paper1")
    source = make_source("oracle")
    result = run_scenario(
        World(cfg), source, out, duration=2.0, progress=False, observers=[GifSink()]
    )
    return result, out


def test_short_paper1_run_writes_every_output(paper1_run) -> None:
    _, out = paper1_run
    for name in (*OUTPUT_FILES, "run.gif"):
        assert (out / name).is_file() and (out / name).stat().st_size > 0, name
    m = json.loads((out / "metrics.json").read_text())
    for key in ("precision", "recall", "iou"):
        assert 0.0 <= m["map"]["per_class"]["pallet_box"][key] <= 1.0
    assert set(m["map"]["per_class"]) <= {"person", "pallet_box", "pallet_jack", "cart", "youbot"}
    assert (
        "rbkairos" not in m["map"]["per_class"] and "rbkairos" not in m["localization"]["per_class"]
    )
    for key in ("x_err", "y_err", "yaw_err", "per_class"):
        assert key in m["localization"]
    for key in ("id_switches", "mota", "idf1"):
        assert key in m["tracking"]
    assert m["ticks"] == 20 and m["timings"]["builder_step"]["count"] == 20


def test_short_paper1_run_gives_sane_metrics(paper1_run) -> None:
    m = paper1_run[0].metrics
    assert m["map"]["mean_iou"] > 0.6
    assert m["localization"]["x_err"] < 0.05 and m["localization"]["y_err"] < 0.05
    assert m["localization"]["yaw_err"] < 0.15
    assert m["tracking"]["id_switches"] == 0 and m["tracking"]["mota"] > 0.7
    assert 0.0 < m["velocity"]["speed_err"] < 0.3  # m/s; the person walks at 0.9
    assert set(m["velocity"]["per_class"]) == {
        "person",
        "pallet_box",
        "pallet_jack",
        "cart",
        "youbot",
    }
    assert m["localization"]["matched"] >= 45  # 5 objects x 10 scored ticks (after the 1 s warm-up)


def test_detection_robots_are_mapped_on_their_bases(paper1_run) -> None:
    # the robots report their LiDAR's pose, 0.3 m ahead of the base; the footprint that
    # the map and /instances carry is the base's (the ground truth's body)
    result, _ = paper1_run
    truth, builder = result.final_truth, result.builder
    robots = {i.robot: i for i in builder.instances if i.is_robot}
    assert set(robots) == {
        n for n, r in zip(truth.names, truth.is_detection_robot, strict=True) if r
    }
    for name, inst in robots.items():
        x, y = truth.objects.params[truth.index(name), :2]
        assert math.hypot(inst.x - x, inst.y - y) < 1e-6, name


def test_outputs_are_what_they_claim(paper1_run) -> None:
    from PIL import Image

    result, out = paper1_run
    smap = StaticMap.from_yaml(out / "static_map.yaml")
    assert smap.shape == result.builder.static_map.shape
    with Image.open(out / "map_semantic.png") as im:  # the map, framed by axes and a legend
        assert im.size[0] >= smap.shape[1] and im.size[1] >= smap.shape[0]
    with Image.open(out / "run.gif") as im:
        assert im.n_frames == 4  # ticks 0, 5, 10, 15
    rows = list(csv.DictReader((out / "tracks.csv").open()))
    assert {
        "stamp",
        "id",
        "class",
        "x",
        "y",
        "yaw",
        "vx",
        "vy",
        "w",
        "l",
        "confidence",
        "seen_by",
    } <= set(rows[0])
    assert {r["class"] for r in rows} >= {"rbkairos", "pallet_box", "person"}
    errors = list(csv.DictReader((out / "errors.csv").open()))
    assert len(errors) == 10 and float(errors[0]["stamp"]) == pytest.approx(1.0)
    assert all(0.0 <= float(e["x_err"]) < 0.1 for e in errors)
    report = (out / "report.md").read_text()
    assert (
        "| 3: Pallet Box |" in report and "(95.05)" in report and "(0.0298)" in report
    )  # paper's figures
    assert "RB-Kairos is the detection robots' class" in report  # not scored, said once
    assert "| 9: RB-Kairos |" not in report and "| 13: Lift |" not in report  # no absent rows


OTHER_FLEET = {
    "name": "other_fleet",
    "duration": 2.0,
    "hall": {"size_x": 14.0, "size_y": 10.0, "centre": [5.0, 0.0], "seed": 3},
    "robots": [{"name": "r1", "motion": {"type": "static", "pose": [0.0, 0.0, 0.0]}}],
    "actors": [
        {"name": "visitor", "class_name": "rbkairos",
         "motion": {"type": "waypoints", "points": [[4.0, -1.0], [4.0, 2.0]], "speed": 0.5, "mode": "once"}},
        {"name": "box", "class_name": "pallet_box", "motion": {"type": "static", "pose": [6.0, 1.0, 0.0]}},
    ],
    "evaluation": {"warmup": 0.5, "map_every": 5, "gif_every": 100},
}  # fmt: skip


def test_another_fleets_robot_is_scored_apart_from_table3(
    tmp_path: Path, light_lidar: str, paper1_run
) -> None:
    data = {**OTHER_FLEET, "robots": [{**OTHER_FLEET["robots"][0], "lidar": light_lidar}]}
    world = World(config_from_dict(ScenarioConfig, data))
    m = run_scenario(world, make_source("oracle"), tmp_path, progress=False).metrics
    other = m["localization_other_robots"]
    assert other["matched"] >= 10 and other["x_err"] < 0.05 and other["y_err"] < 0.05
    assert "rbkairos" not in m["localization"]["per_class"]  # not in Table 3
    assert "Robots of another fleet" in (tmp_path / "report.md").read_text()
    # paper1 has no robot of another fleet: nothing scored, nothing said
    result, out = paper1_run
    assert result.metrics["localization_other_robots"] is None
    assert "another fleet" not in (out / "report.md").read_text()


REID = {
    "name": "reid_short",
    "duration": 8.0,
    "hall": {"size_x": 16.0, "size_y": 10.0, "centre": [6.0, 0.0], "seed": 2},
    "robots": [{"name": "r1", "motion": {"type": "static", "pose": [0.0, 0.0, 0.0]}}],
    "actors": [
        {"name": "walker", "class_name": "person", "shape": 2,
         "motion": {"type": "waypoints", "points": [[8.0, 0.0], [12.5, 0.0]], "speed": 1.0, "mode": "pingpong"}},
        {"name": "chair", "class_name": "chair", "motion": {"type": "static", "pose": [4.0, 1.5, 0.0]}},
    ],
    "evaluation": {"map_every": 5, "gif_every": 100},
}  # fmt: skip


def test_reid_keeps_the_id(tmp_path: Path, light_lidar: str) -> None:
    data = {**REID, "robots": [{**REID["robots"][0], "lidar": light_lidar}]}
    world = World(config_from_dict(ScenarioConfig, data))
    source = make_source("oracle", config=OracleConfig(false_positive_rate=0.0))
    result = run_scenario(world, source, tmp_path, progress=False)
    m = result.metrics
    assert m["visibility"]["walker"]["longest_gap_s"] > 3.0  # out of every robot's view > 3 s
    assert m["tracking"]["id_switches"] == 0
    rows = list(csv.DictReader((tmp_path / "tracks.csv").open()))
    ids = {int(r["id"]) for r in rows if r["class"] == "person"}
    assert len(ids) == 1  # one id, before and after the gap
    last = [r for r in rows if r["class"] == "person" and float(r["stamp"]) == pytest.approx(7.9)]
    assert last and last[0]["state"] == "tracked"
    assert float(last[0]["x"]) == pytest.approx(world.truth(7.9).objects.x[1], abs=0.2)
    assert np.isfinite(m["localization"]["x_err"])


def _metrics(name: str, seg: dict, loc: dict, switches: int) -> dict:
    trk = {"id_switches": switches, "fragmentations": 0, "matches": 10, "misses": 0, "false_positives": 0,
           "mota": 0.9, "motp": 0.02, "idf1": 0.95, "precision": 1.0, "recall": 0.9}  # fmt: skip
    return {
        "scenario": name, "source": "oracle", "seed": 0, "duration_s": 5.0, "ticks": 50, "robots": ["r1"],
        "map": {"per_class": seg, "snapshots": 20}, "localization": {"per_class": loc}, "tracking": trk,
        "goals": {},
    }  # fmt: skip


def test_merged_table3_pools_the_runs() -> None:
    from coopmap.scenario import write_report
    from coopmap.scenario.report import merge_metrics

    a = _metrics(
        "paper1",
        {"person": {"precision": 0.8, "recall": 0.6, "iou": 0.5, "samples": 10}},
        {"person": {"x_err": 0.02, "y_err": 0.01, "yaw_err": 0.1, "samples": 100}},
        0,
    )
    b = _metrics(
        "paper2",
        {"lift": {"precision": 1.0, "recall": 1.0, "iou": 0.9, "samples": 10}},
        {"lift": {"x_err": 0.04, "y_err": 0.01, "yaw_err": 0.0, "samples": 300}},
        1,
    )
    assert merge_metrics([a, b])["localization_other_robots"] is None  # neither has one
    a["localization_other_robots"] = {
        "x_err": 0.1,
        "y_err": 0.2,
        "yaw_err": 0.3,
        "matched": 30,
        "missed": 2,
    }
    b["localization_other_robots"] = {
        "x_err": 0.3,
        "y_err": 0.2,
        "yaw_err": 0.1,
        "matched": 10,
        "missed": 0,
    }
    m = merge_metrics([a, b])
    other = m["localization_other_robots"]
    assert other["x_err"] == pytest.approx((0.1 * 30 + 0.3 * 10) / 40)  # pooled over matches
    assert (other["matched"], other["missed"]) == (40, 2)
    assert m["scenario"] == "paper1+paper2" and list(m["map"]["per_class"]) == ["person", "lift"]
    assert m["map"]["mean_iou"] == pytest.approx(0.7)
    assert m["localization"]["x_err"] == pytest.approx((0.02 * 100 + 0.04 * 300) / 400)  # pooled
    assert m["tracking"]["id_switches"] == 1 and not m["goals"]["tracking.id_switches == 0"]["met"]
    report = write_report(m)
    assert "| 0: Person | 80.00 (63.92)" in report and "| 13: Lift | 100.00 (91.06)" in report
    assert "Robots of another fleet" in report and "over 40 matches (2 missed)" in report
