"""The detector node's parameters as a DetectorConfig, and the CLI's check of --backend."""

from __future__ import annotations

import pytest

pytest.importorskip("rclpy", reason="ROS 2 wheels not installed")

import coopmap.cli as cli
from coopmap.errors import ConfigError
from coopmap.ros.detector_node import detector_config_from_parameters


def test_backend_parameter_reaches_the_detector_config() -> None:
    assert detector_config_from_parameters({"weights": ""}).backend == "torch"
    cfg = detector_config_from_parameters({"weights": "", "backend": "onnx", "threads": 1})
    assert (cfg.backend, cfg.threads) == ("onnx", 1)


def test_unknown_backend_parameter_names_the_parameter() -> None:
    with pytest.raises(ConfigError, match="detector parameter backend: Input should be"):
        detector_config_from_parameters({"weights": "", "backend": "tensorrt"})


@pytest.mark.parametrize("cmd", [["ros", "detector", "--robot", "r0"], ["ros", "launch"]])
def test_cli_rejects_an_unknown_backend_before_starting_anything(
    cmd: list[str], capsys: pytest.CaptureFixture[str]
) -> None:
    assert cli.run([*cmd, "--backend", "tensorrt"]) == 2
    assert "--backend must be 'torch' or 'onnx', got 'tensorrt'" in capsys.readouterr().err


def test_seg_min_area_parameter_reaches_the_detector_config() -> None:
    assert detector_config_from_parameters({"weights": ""}).seg_min_area == 0.08
    assert detector_config_from_parameters({"weights": "", "seg_min_area": 0.0}).seg_min_area == 0
    with pytest.raises(ConfigError, match="detector parameter seg_min_area"):
        detector_config_from_parameters({"weights": "", "seg_min_area": -1.0})
