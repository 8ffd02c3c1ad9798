"""The LiDAR sensor model: profiles, ray pattern, range noise, intensity, instance ids."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from coopmap.config import config_from_dict
from coopmap.errors import ConfigError, SimulationError
from coopmap.sim.lidar import LIDAR_PRESETS, RayCaster, lidar_profile, ray_directions

SENSOR = np.eye(4)
SENSOR[2, 3] = 0.5  # 0.5 m above the floor plane z = 0


def _wall_scene(x: float = 5.0, reflectivity: float = 0.8) -> RayCaster:
    """A 0.2 m thick wall whose front face is the plane x = ``x``, and a floor."""
    rc = RayCaster()
    wall = trimesh.creation.box((0.2, 40.0, 6.0))
    wall.apply_translation((x + 0.1, 0.0, 2.5))
    rc.add_mesh(wall.vertices, wall.faces, 7, reflectivity)
    floor = trimesh.creation.box((80.0, 80.0, 0.1))
    floor.apply_translation((0.0, 0.0, -0.05))
    rc.add_mesh(floor.vertices, floor.faces, -1, 0.3)
    return rc


def test_presets_load_with_their_ring_patterns() -> None:
    xt = lidar_profile("xt32")
    np.testing.assert_allclose(np.rad2deg(xt.elevations()), np.arange(-16, 16), atol=1e-9)
    assert (xt.azimuth_steps, xt.num_rays, xt.min_range, xt.max_range) == (2000, 64000, 0.01, 30.0)
    assert (xt.range_noise_mean, xt.range_noise_std) == (0.005, 0.01)
    vlp = lidar_profile("vlp16")
    np.testing.assert_allclose(np.rad2deg(vlp.elevations()), np.arange(-15, 16, 2), atol=1e-9)
    assert vlp.num_rays == 16 * 1800 and vlp.max_range == 100.0
    os1 = lidar_profile("os1_64")
    assert os1.channels == 64 and os1.max_range == 120.0
    assert np.rad2deg(os1.elevations()[[0, -1]]).round(3).tolist() == [-22.5, 22.5]
    assert lidar_profile("os1_64_2048").num_rays == 64 * 2048
    assert set(LIDAR_PRESETS) == {"xt32", "vlp16", "os1_64", "os1_64_2048"}


def test_bad_profiles_are_rejected_with_the_value() -> None:
    with pytest.raises(SimulationError, match="unknown LiDAR profile 'hdl64'"):
        lidar_profile("hdl64")
    base = {"name": "x", "channels": 2, "azimuth_steps": 10}
    with pytest.raises(ConfigError, match="vertical_angles has 3 entries, channels is 2"):
        config_from_dict(type(lidar_profile()), {**base, "vertical_angles": [0, 1, 2]})
    with pytest.raises(ConfigError, match="max_range"):
        config_from_dict(type(lidar_profile()), {**base, "min_range": 5.0, "max_range": 1.0})
    with pytest.raises(ConfigError, match="unknown key"):
        config_from_dict(type(lidar_profile()), {**base, "beams": 3})


def test_ray_directions_are_unit_ring_major() -> None:
    p = lidar_profile("xt32")
    d = ray_directions(p)
    assert d.shape == (64000, 3) and d.dtype == np.float32
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0, atol=1e-6)
    el = np.rad2deg(np.arcsin(d[:, 2])).reshape(32, 2000)
    np.testing.assert_allclose(el[:, 0], np.arange(-16, 16), atol=1e-4)
    assert np.ptp(el, axis=1).max() < 1e-4  # one elevation per ring
    az = np.rad2deg(np.arctan2(d[:2000, 1], d[:2000, 0])) % 360
    np.testing.assert_allclose(np.diff(az[:10]), 0.18, atol=1e-4)


def test_noise_free_scan_hits_the_wall_exactly() -> None:
    pts, ids = _wall_scene(5.0).scan(SENSOR, lidar_profile("xt32"), rng=None)
    wall = pts[ids == 7]
    assert len(wall) > 5000
    np.testing.assert_allclose(wall[:, 0], 5.0, atol=1e-3)
    floor = pts[ids == -1]
    np.testing.assert_allclose(floor[:, 2], -0.5, atol=1e-3)  # the floor is 0.5 m below the sensor
    assert pts.dtype == np.float32 and pts.shape[1] == 4 and ids.dtype == np.int32


def test_range_noise_has_the_profile_mean_and_std() -> None:
    p = lidar_profile("xt32")
    rc = _wall_scene(5.0)
    clean, ids0 = rc.scan(SENSOR, p, rng=None)
    noisy, ids1 = rc.scan(SENSOR, p, rng=np.random.default_rng(3))
    assert np.array_equal(ids0, ids1)  # no dropout: the same rays return
    err = np.linalg.norm(noisy[:, :3], axis=1) - np.linalg.norm(clean[:, :3], axis=1)
    assert err.mean() == pytest.approx(0.005, abs=0.0005)
    assert err.std() == pytest.approx(0.01, abs=0.0005)


def test_dropout_removes_that_fraction_of_beams() -> None:
    p = lidar_profile("xt32").model_copy(update={"dropout": 0.3})
    rc = _wall_scene()
    full, _ = rc.scan(SENSOR, lidar_profile("xt32"), rng=None)
    part, _ = rc.scan(SENSOR, p, rng=np.random.default_rng(0))
    assert len(part) / len(full) == pytest.approx(0.7, abs=0.01)


def test_intensity_is_reflectivity_times_cos_incidence() -> None:
    pts, ids = _wall_scene(5.0, reflectivity=0.8).scan(SENSOR, lidar_profile("xt32"), rng=None)
    wall = pts[ids == 7]
    cos = wall[:, 0] / np.linalg.norm(wall[:, :3], axis=1)  # the wall's normal is -x
    np.testing.assert_allclose(wall[:, 3], 0.8 * cos, atol=1e-3)
    assert pts[:, 3].min() >= 0.0 and pts[:, 3].max() <= 1.0


def test_misses_and_far_hits_are_dropped() -> None:
    rc = RayCaster()
    cube = trimesh.creation.box((1.0, 1.0, 1.0))
    cube.apply_translation((3.0, 0.0, 0.5))
    rc.add_mesh(cube.vertices, cube.faces, 4, 0.5)
    pts, ids = rc.scan(SENSOR, lidar_profile("xt32"), rng=None)
    assert len(pts) > 100 and set(ids.tolist()) == {4}
    assert np.all(np.abs(pts[:, 0] - 3.0) <= 0.5 + 1e-4)
    far = lidar_profile("xt32").model_copy(update={"max_range": 2.0})
    assert len(rc.scan(SENSOR, far, rng=None)[0]) == 0


def test_pose_moves_and_turns_the_sensor() -> None:
    """Facing -x from x = 10, the wall at x = 5 is 5 m ahead: it appears at sensor x = +5."""
    pose = np.eye(4)
    pose[:3, :3] = [[-1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, 1.0]]
    pose[:3, 3] = [10.2, 0.0, 0.5]
    rc = RayCaster()
    wall = trimesh.creation.box((0.2, 40.0, 6.0))
    wall.apply_translation((5.1, 0.0, 2.5))  # faces at x = 5.0 and 5.2
    rc.add_mesh(wall.vertices, wall.faces, 1, 0.5)
    pts, _ = rc.scan(pose, lidar_profile("xt32"), rng=None)
    np.testing.assert_allclose(pts[:, 0], 5.0, atol=1e-3)


def test_bad_inputs_raise() -> None:
    with pytest.raises(SimulationError, match="no meshes"):
        RayCaster().scan(SENSOR, lidar_profile(), None)
    with pytest.raises(SimulationError, match=r"\(4, 4\) matrix, got shape \(3, 3\)"):
        _wall_scene().scan(np.eye(3), lidar_profile(), None)
    with pytest.raises(SimulationError, match=r"\(V, 3\) vertices"):
        RayCaster().add_mesh(np.zeros((3, 2)), np.zeros((1, 3)), 1)
