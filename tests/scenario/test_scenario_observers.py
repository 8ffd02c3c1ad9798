"""Observers of run_scenario: called once per tick and once at the end, read-only (the
scores do not change with them), none by default (no GIF); the deprecated ``gif`` keyword
maps to the GIF observer."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from coopmap.config import config_from_dict
from coopmap.scenario import GifSink, RunObserver, TickEvent, World, make_source, run_scenario
from coopmap.scenario.config import ScenarioConfig
from coopmap.scenario.run import ScenarioResult

SMALL = {
    "name": "small",
    "duration": 1.0,
    "hall": {"size_x": 12.0, "size_y": 8.0, "centre": [5.0, 0.0], "seed": 1},
    "robots": [
        {"name": "r1", "motion": {"type": "static", "pose": [0.0, 0.0, 0.0]}},
        {"name": "r2", "motion": {"type": "static", "pose": [9.0, 1.0, 3.14]}},
    ],
    "actors": [
        {"name": "box", "class_name": "pallet_box",
         "motion": {"type": "static", "pose": [4.0, 0.5, 0.0]}},
    ],
    "evaluation": {"warmup": 0.0, "map_every": 2, "gif_every": 3},
}  # fmt: skip


class Recorder:
    """Counts the calls and keeps what it was told."""

    def __init__(self) -> None:
        self.events: list[TickEvent] = []
        self.finished: list[ScenarioResult] = []

    def on_tick(self, event: TickEvent) -> None:
        self.events.append(event)

    def on_finish(self, result: ScenarioResult) -> None:
        self.finished.append(result)


@pytest.fixture
def world(light_lidar: str) -> World:
    data = {**SMALL, "robots": [{**r, "lidar": light_lidar} for r in SMALL["robots"]]}
    return World(config_from_dict(ScenarioConfig, data))


def test_observers_are_told_every_tick_once_and_the_end_once(world: World, tmp_path: Path) -> None:
    a, b = Recorder(), Recorder()
    assert isinstance(a, RunObserver)
    result = run_scenario(world, make_source("oracle"), tmp_path, progress=False, observers=[a, b])
    n = result.metrics["ticks"]
    assert n == 10
    for rec in (a, b):
        assert [e.tick.index for e in rec.events] == list(range(n))
        assert rec.finished == [result]
    first, last = a.events[0], a.events[-1]
    assert [f.robot for f in first.frames] == ["r1", "r2"]
    assert all(f.stamp == pytest.approx(first.tick.stamp) for f in first.frames)
    assert last.builder is result.builder and last.world is world
    assert list(last.steps) and max(last.steps) <= last.tick.stamp + 1e-9
    assert result.metrics["timings"]["observers"]["count"] == n


def test_without_observers_no_gif_and_the_same_scores(world: World, tmp_path: Path) -> None:
    plain = run_scenario(world, make_source("oracle"), tmp_path / "a", progress=False)
    assert not (tmp_path / "a" / "run.gif").exists() and "run.gif" not in plain.files
    gif = GifSink()
    watched = run_scenario(
        world, make_source("oracle"), tmp_path / "b", progress=False, observers=[gif]
    )
    assert watched.files["run.gif"] == tmp_path / "b" / "run.gif" == gif.path
    assert len(gif.frames) == 4  # ticks 0, 3, 6, 9 (gif_every 3)
    assert (tmp_path / "b" / "run.gif").read_bytes()[:6] == b"GIF89a"
    for key in ("map", "localization", "tracking", "final_table", "builder"):
        a = json.loads((tmp_path / "a" / "metrics.json").read_text())[key]
        b = json.loads((tmp_path / "b" / "metrics.json").read_text())[key]
        assert a == b, key


def test_a_run_without_a_folder_writes_no_gif(world: World) -> None:
    gif = GifSink()
    result = run_scenario(world, make_source("oracle"), None, progress=False, observers=[gif])
    assert result.out_dir is None and gif.frames and gif.path is None and not result.files


def test_the_deprecated_gif_keyword_maps_to_the_gif_observer(world: World, tmp_path: Path) -> None:
    with pytest.warns(DeprecationWarning, match=r"observers=\[GifSink\(\)\]"):
        run_scenario(world, make_source("oracle"), tmp_path / "off", progress=False, gif=False)
    assert not (tmp_path / "off" / "run.gif").exists()
    with pytest.warns(DeprecationWarning):
        result = run_scenario(
            world, make_source("oracle"), tmp_path / "on", progress=False, gif=True
        )
    assert (tmp_path / "on" / "run.gif").is_file() and "run.gif" in result.files


def test_instance_picture_marks_lost_instances(monkeypatch: pytest.MonkeyPatch) -> None:
    # a lost walker is not painted (she was moving), so her id alone would stand on an
    # empty floor: the label says she is lost
    import numpy as np

    from coopmap import scenario
    from coopmap.boxes import Boxes
    from coopmap.geometry import Pose2D
    from coopmap.mapping import MapBuilder, StaticMap
    from coopmap.mapping.synthetic import synthetic_frame

    hall = StaticMap.empty(12.0, 8.0, origin=(-1.0, -1.0))
    b = MapBuilder(hall)
    for k in range(40):  # walking +x for 2 s, then the robot looks away for 2 s
        t = 0.1 * k
        walker = Boxes([0], [[3.0 + 0.8 * t, 3.0, 0.9, 0.5, 0.35, 1.7, 0.0]], frame="map")
        pose = Pose2D(0.0, 3.0, 0.0 if t < 2.0 else np.pi)
        b.submit(synthetic_frame("r1", t, pose, walker))
        b.step(t + 0.05)
    seen: list[list[str]] = []

    def capture(img, smap, xy, texts, scale):  # type: ignore[no-untyped-def]
        seen.append(list(texts))
        return img

    monkeypatch.setattr(scenario.observers, "draw_labels", capture)
    scenario.observers.instance_picture(b, hall)
    people = [i for i in b.instances if i.cls == 0]
    assert len(people) == 1 and people[0].state == "lost"
    assert f"{people[0].id} (lost)" in seen[0]
