"""The map_server map reader / writer and the map grid geometry."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from PIL import Image

from coopmap.errors import MappingError
from coopmap.mapping import StaticMap


def _random_map(seed: int = 0) -> StaticMap:
    rng = np.random.default_rng(seed)
    occ = rng.choice(np.array([-1, 0, 100], np.int8), size=(37, 53))
    return StaticMap(occ, resolution=0.05, origin=(-1.5, 2.25, 0.0))


def test_yaml_pgm_round_trip(tmp_path: Path) -> None:
    m = _random_map()
    m.save(tmp_path / "hall.yaml")
    assert (tmp_path / "hall.pgm").read_bytes()[:2] == b"P5"
    back = StaticMap.from_yaml(tmp_path / "hall.yaml")
    np.testing.assert_array_equal(back.occupancy, m.occupancy)
    assert back.resolution == m.resolution and back.origin == m.origin
    meta = yaml.safe_load((tmp_path / "hall.yaml").read_text())
    assert meta["image"] == "hall.pgm" and meta["mode"] == "trinary"


def test_pgm_top_row_is_the_largest_y(tmp_path: Path) -> None:
    m = StaticMap.empty(1.0, 0.5, resolution=0.1)
    m.occupancy[0, 0] = 100  # cell at the origin: bottom-left of the picture
    m.save(tmp_path / "m.yaml")
    img = np.asarray(Image.open(tmp_path / "m.pgm"))
    assert img.shape == (5, 10) and img[-1, 0] == 0 and img[0, 0] == 254


def test_reads_map_server_thresholds_and_negate(tmp_path: Path) -> None:
    shades = np.array([[0, 100, 205, 254, 255]], np.uint8)
    Image.fromarray(shades).save(tmp_path / "m.png")
    meta = {
        "image": "m.png",
        "resolution": 0.1,
        "origin": [0, 0, 0],
        "negate": 0,
        "occupied_thresh": 0.65,
        "free_thresh": 0.196,
    }
    (tmp_path / "m.yaml").write_text(yaml.safe_dump(meta))
    assert StaticMap.from_yaml(tmp_path / "m.yaml").occupancy.tolist() == [[100, -1, -1, 0, 0]]
    (tmp_path / "m.yaml").write_text(yaml.safe_dump({**meta, "negate": 1}))
    assert StaticMap.from_yaml(tmp_path / "m.yaml").occupancy.tolist() == [[0, -1, 100, 100, 100]]


def test_bad_yaml_names_the_problem(tmp_path: Path) -> None:
    (tmp_path / "a.yaml").write_text("resolution: 0.05\norigin: [0, 0, 0]\n")
    with pytest.raises(MappingError, match="lacks 'image'"):
        StaticMap.from_yaml(tmp_path / "a.yaml")
    (tmp_path / "b.yaml").write_text("image: nope.pgm\nresolution: 0.05\norigin: [0, 0, 0]\n")
    with pytest.raises(MappingError, match="cannot read map image"):
        StaticMap.from_yaml(tmp_path / "b.yaml")
    (tmp_path / "c.yaml").write_text(
        "image: x.pgm\nresolution: 0.05\norigin: [0, 0, 0]\nmode: fancy\n"
    )
    with pytest.raises(MappingError, match="map mode 'fancy'"):
        StaticMap.from_yaml(tmp_path / "c.yaml")
    with pytest.raises(MappingError, match="cannot read map yaml"):
        StaticMap.from_yaml(tmp_path / "missing.yaml")


def test_invalid_values_are_rejected() -> None:
    with pytest.raises(MappingError, match=r"-1 or 0\.\.100"):
        StaticMap(np.full((3, 3), 7, np.int16) * 20)
    with pytest.raises(MappingError, match="resolution must be > 0"):
        StaticMap(np.zeros((3, 3), np.int8), resolution=0.0)


def test_empty_map_size_and_default_cell() -> None:
    m = StaticMap.empty(10.0, 5.0, origin=(1.0, 2.0))
    assert m.resolution == pytest.approx(10 / 152)
    assert m.shape == (76, 152) and (m.occupancy == 0).all()
    assert m.size == pytest.approx((10.0, 5.0))


@pytest.mark.parametrize("yaw", [0.0, 0.7])
def test_world_cell_round_trip(yaw: float) -> None:
    m = StaticMap(np.zeros((20, 30), np.int8), resolution=0.1, origin=(1.0, -2.0, yaw))
    rng = np.random.default_rng(1)
    xy = rng.uniform(-3, 3, (50, 2))
    np.testing.assert_allclose(m.cell_to_world(m.world_to_cell(xy)), xy, atol=1e-12)
    # the origin is the corner of cell (0, 0); +x runs along the columns
    np.testing.assert_allclose(m.world_to_cell(np.array([1.0, -2.0])), [0.0, 0.0], atol=1e-12)
    step = np.array([1.0 + 0.1 * math.cos(yaw), -2.0 + 0.1 * math.sin(yaw)])
    np.testing.assert_allclose(m.world_to_cell(step), [0.0, 1.0], atol=1e-12)
