"""The scene sampler: determinism, collision-free footprints, catalogue dimensions, config."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from coopmap.classes import CLASSES
from coopmap.config import config_from_dict, load_config, preset_path
from coopmap.errors import ConfigError
from coopmap.sim.scene import SceneConfig, sample_scene


@pytest.fixture(scope="module")
def scenes() -> list:
    cfg = SceneConfig()
    return [sample_scene(cfg, np.random.default_rng(i), hall_seed=i % 3) for i in range(12)]


def test_same_seed_same_scene() -> None:
    cfg = SceneConfig()
    a = sample_scene(cfg, np.random.default_rng(5), hall_seed=1)
    b = sample_scene(cfg, np.random.default_rng(5), hall_seed=1)
    assert a.class_ids().tolist() == b.class_ids().tolist()
    assert [o.pose for o in a.objects] == [o.pose for o in b.objects]
    for sa, sb in zip(a.static, b.static, strict=True):
        assert np.array_equal(sa.vertices, sb.vertices)
    c = sample_scene(cfg, np.random.default_rng(6), hall_seed=1)
    assert [o.pose for o in a.objects] != [o.pose for o in c.objects]


def test_objects_never_intersect(scenes: list) -> None:
    gap = SceneConfig().gap
    for scene in scenes:
        fps = [o.footprint() for o in scene.objects]
        for p, q in itertools.combinations(fps, 2):
            assert p.distance(q) >= gap - 1e-9
        # the mesh stays inside its footprint box, so meshes cannot intersect either
        for o in scene.objects:
            v = o.world_vertices()
            local = o.pose.inverse().apply(v[:, :2])
            w, length, h = o.asset.dims
            assert np.all(np.abs(local[:, 0]) <= length / 2 + 1e-6)
            assert np.all(np.abs(local[:, 1]) <= w / 2 + 1e-6)
            assert v[:, 2].min() == pytest.approx(0.0, abs=1e-6)  # upright, on the floor
            assert v[:, 2].max() == pytest.approx(h, abs=1e-6)


def test_dims_within_the_catalogue(scenes: list) -> None:
    seen = set()
    for scene in scenes:
        for o in scene.objects:
            info = CLASSES[o.class_id]
            seen.add(o.class_id)
            for d, lo, hi in zip(o.asset.dims, info.dims_min, info.dims_max, strict=True):
                assert lo - 1e-6 <= d <= hi + 1e-6, (info.name, o.asset.dims)
    assert len(seen) >= 10


def test_instance_ids_and_sensor(scenes: list) -> None:
    for scene in scenes:
        assert [o.instance_id for o in scene.objects] == list(range(1, len(scene.objects) + 1))
        assert scene.sensor_pose()[2, 3] == 0.5
        ego = [s for s in scene.static if s.name.startswith("ego/")]
        assert len(ego) == 1 and ego[0].vertices[:, 0].max() < 0.0  # the body is behind the sensor
        assert ego[0].vertices[:, 2].max() < 0.5  # and below it


def test_counts_respect_the_caps() -> None:
    cfg = config_from_dict(
        SceneConfig,
        {
            "n_max_robots": 0,
            "n_min_people": 2,
            "n_max_people": 2,
            "n_min_objects": 0,
            "n_max_objects": 0,
        },
    )
    for i in range(4):
        scene = sample_scene(cfg, np.random.default_rng(i), hall_seed=0)
        assert scene.class_ids().tolist() == [0, 0]


def test_class_weights_steer_the_classes() -> None:
    weights = {c.name: 0.0 for c in CLASSES if c.group == "object"} | {"cart": 1.0}
    cfg = config_from_dict(
        SceneConfig,
        {"class_weights": weights, "n_max_robots": 0, "n_max_people": 0, "n_min_objects": 3},
    )
    scene = sample_scene(cfg, np.random.default_rng(0), hall_seed=0)
    assert set(scene.class_ids().tolist()) == {6}


def test_config_errors_name_the_value() -> None:
    with pytest.raises(ConfigError, match=r"n_min_people \(5\) exceeds n_max_people \(2\)"):
        config_from_dict(SceneConfig, {"n_min_people": 5, "n_max_people": 2})
    with pytest.raises(ConfigError, match="unknown classes \\['forklift'\\]"):
        config_from_dict(SceneConfig, {"class_weights": {"forklift": 1.0}})
    with pytest.raises(ConfigError, match=r"hall\.colour: unknown key"):
        config_from_dict(SceneConfig, {"hall": {"colour": "red"}})


def test_the_default_preset_loads() -> None:
    from coopmap.sim.generate import GeneratorConfig

    cfg = load_config(GeneratorConfig, preset_path("default", "sim"))
    assert cfg.scene.sensor_height == 0.5 and cfg.min_cells == 15
    assert cfg.profile().name == "xt32"
