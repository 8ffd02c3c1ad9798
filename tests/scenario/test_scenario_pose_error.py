"""The robots' localisation error model (AMCL-like noise + slow drift), off by default."""

from __future__ import annotations

import math

import numpy as np
import pytest

from coopmap.errors import ConfigError
from coopmap.geometry import Pose2D
from coopmap.scenario import load_scenario_config
from coopmap.scenario.config import PoseErrorSpec
from coopmap.scenario.motion import PoseError


def test_off_by_default_the_reported_pose_is_exact() -> None:
    cfg = load_scenario_config("paper1")
    assert not cfg.pose_error.enabled
    err = PoseError(cfg.pose_error, cfg.seed, 0)
    p = Pose2D(1.0, 2.0, 0.5)
    assert err.apply(p, 3.0) is p


def test_noise_and_drift_have_the_configured_size_and_are_seeded() -> None:
    spec = PoseErrorSpec(enabled=True, sigma_xy=0.03, sigma_yaw_deg=1.0, drift_xy=0.0)
    err = PoseError(spec, 1, 0)
    off = np.array([err.offset(0.1 * k) for k in range(2000)])
    assert np.std(off[:, 0]) == pytest.approx(0.03, rel=0.1)
    assert np.std(off[:, 2]) == pytest.approx(math.radians(1.0), rel=0.1)
    assert err.offset(1.3) == PoseError(spec, 1, 0).offset(1.3)  # same seed, same error
    assert err.offset(1.3) != PoseError(spec, 1, 1).offset(1.3)  # another robot
    drift = PoseError(PoseErrorSpec(enabled=True, sigma_xy=0, sigma_yaw_deg=0), 1, 0)
    d = np.array([drift.offset(0.1 * k)[0] for k in range(600)])
    assert 0.0 < np.abs(d).max() <= 0.05 + 1e-9  # slow: small steps
    assert np.abs(np.diff(d)).max() < 0.002


def test_limits_are_validated(tmp_path) -> None:  # type: ignore[no-untyped-def]
    text = (
        "name: x\nrobots: [{name: r, motion: {type: static, pose: [0, 0, 0]}}]\n"
        "pose_error: {enabled: true, sigma_xy: 5.0}\n"
    )
    (tmp_path / "s.yaml").write_text(text)
    with pytest.raises(ConfigError, match="sigma_xy"):
        load_scenario_config(tmp_path / "s.yaml")


def test_load_scenario_switches_the_model_on_and_keeps_its_settings(tmp_path) -> None:  # type: ignore[no-untyped-def]
    from coopmap.scenario import load_scenario

    text = (
        "name: x\nrobots: [{name: r, motion: {type: static, pose: [0, 0, 0]}}]\n"
        "pose_error: {enabled: false, sigma_xy: 0.07}\n"
    )
    (tmp_path / "s.yaml").write_text(text)
    on = load_scenario(tmp_path / "s.yaml", pose_error=True).config.pose_error
    assert on.enabled and on.sigma_xy == 0.07  # only enabled changes
    assert not load_scenario(tmp_path / "s.yaml").config.pose_error.enabled
    assert not load_scenario(tmp_path / "s.yaml", pose_error=False).config.pose_error.enabled


def test_cli_pose_error_reaches_the_metrics_and_the_report(tmp_path) -> None:  # type: ignore[no-untyped-def]
    import json

    from typer.testing import CliRunner

    from coopmap.cli import app

    out = tmp_path / "amcl"
    args = ["map", "--scenario", "reid", "--duration", "1.5", "--no-gif", "--out", str(out)]
    result = CliRunner().invoke(app, [*args, "--pose-error"])
    assert result.exit_code == 0, result.output
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["pose_error"]["enabled"] is True
    assert (
        "AMCL-like error (noise 3 cm, 1 deg; drift 5 cm, 0.5 deg)"
        in (out / "report.md").read_text()
    )
