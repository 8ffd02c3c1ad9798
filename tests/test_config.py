"""Typed configuration: presets load, bad files fail naming the file, the field and the value."""

from __future__ import annotations

from pathlib import Path

import pytest

from coopmap.bev import BEVGeometry
from coopmap.config import StrictModel, config_from_dict, load_config, preset_path
from coopmap.errors import ConfigError


class Detector(StrictModel):
    """A nested model as the other stages build them."""

    name: str = "paper"
    threshold: float = 0.3
    bev: BEVGeometry = BEVGeometry()


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "cfg.yaml"
    path.write_text(text)
    return path


def test_presets_load() -> None:
    paper = load_config(BEVGeometry, preset_path("paper", "bev"))
    assert paper == BEVGeometry() and paper.shape == (608, 608)
    assert paper.res_x == pytest.approx(10 / 608) and paper.z_range == pytest.approx(3.5)
    fast = load_config(BEVGeometry, preset_path("fast", "bev"))
    assert fast.shape == (320, 320) and fast.model_copy(update={"rows": 608, "cols": 608}) == paper
    assert paper.downsampled(4).shape == (152, 152)


def test_unknown_key_names_file_and_key(tmp_path: Path) -> None:
    path = write(tmp_path, "rows: 608\ncolumns: 608\n")
    with pytest.raises(
        ConfigError,
        match=r"invalid configuration in .*cfg\.yaml:\n  columns: unknown key \(got 608\)",
    ):
        load_config(BEVGeometry, path)


def test_unknown_nested_key_names_its_path(tmp_path: Path) -> None:
    path = write(tmp_path, "name: x\nbev:\n  rows: 304\n  resolution: 0.01\n")
    with pytest.raises(
        ConfigError, match=r"cfg\.yaml:\n  bev\.resolution: unknown key \(got 0\.01\)"
    ):
        load_config(Detector, path)
    assert load_config(Detector, write(tmp_path, "bev:\n  rows: 304\n")).bev.rows == 304


@pytest.mark.parametrize(
    ("text", "pattern"),
    [
        ("rows: many\n", r"rows: Input should be a valid integer.*\(got 'many'\)"),
        ("rows: -8\n", r"rows must be > 0, got -8"),
        ("min_x: 4.0\nmax_x: 2.0\n", r"max_x \(2\.0\) must be greater than min_x \(4\.0\)"),
        ("bev:\n  max_z: nope\n", r"bev\.max_z: Input should be a valid number.*\(got 'nope'\)"),
        ("threshold: [1, 2]\n", r"threshold: Input should be a valid number.*\(got \[1, 2\]\)"),
    ],
)
def test_bad_values_name_field_and_value(tmp_path: Path, text: str, pattern: str) -> None:
    model = Detector if text.startswith(("bev", "threshold")) else BEVGeometry
    with pytest.raises(ConfigError, match=r"cfg\.yaml"):
        load_config(model, write(tmp_path, text))
    with pytest.raises(ConfigError, match=pattern):
        load_config(model, write(tmp_path, text))


def test_not_yaml_not_a_mapping_and_missing(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=r"cfg\.yaml is not valid YAML"):
        load_config(BEVGeometry, write(tmp_path, "rows: [608\n"))
    with pytest.raises(ConfigError, match=r"top level must be a mapping, got list"):
        load_config(BEVGeometry, write(tmp_path, "- 1\n- 2\n"))
    with pytest.raises(ConfigError, match=r"cannot read configuration file .*nothere\.yaml"):
        load_config(BEVGeometry, tmp_path / "nothere.yaml")
    with pytest.raises(ConfigError, match=r"no bev preset named 'huge'"):
        preset_path("huge", "bev")


def test_config_from_dict_and_frozen_geometry() -> None:
    with pytest.raises(ConfigError, match=r"<dict>:\n  bev\.colz: unknown key \(got 3\)"):
        config_from_dict(Detector, {"bev": {"colz": 3}})
    g = BEVGeometry()
    with pytest.raises(ValueError, match="frozen"):
        g.rows = 5  # type: ignore[misc]
