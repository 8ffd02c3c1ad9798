"""``coopmap bev`` and the interim ``coopmap demo``."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from PIL import Image
from typer.testing import CliRunner

from coopmap.cli import app
from coopmap.errors import CoopmapError, DatasetError
from coopmap.io import write_points
from coopmap.paths import SHARED_ENV, package_dir, real_scans_dir, shared_dir

runner = CliRunner()


def test_bev_renders_a_scan(tmp_path: Path) -> None:
    pts = np.array([[9.0, 4.0, 0.0, 0.0]] * 10 + [[1.0, -4.0, -0.4, 0.0]], np.float32)
    write_points(tmp_path / "scan.bin", pts)
    out = tmp_path / "bev.png"
    result = runner.invoke(
        app, ["bev", str(tmp_path / "scan.bin"), "--out", str(out), "--config", "fast"]
    )
    assert result.exit_code == 0, result.output
    assert "occupied cells" in result.output and "320 x 320" in result.output
    img = np.asarray(Image.open(out))
    assert img.shape == (320, 320, 3)
    lit = np.argwhere(img.any(axis=2))
    # cell (288, 288) = x 9 m (ahead), y +4 m (left): near the picture's top-left corner;
    # cell (32, 32) = x 1 m, y -4 m: near its bottom-right corner
    assert {(int(r), int(c)) for r, c in lit} == {(319 - 288, 319 - 288), (319 - 32, 319 - 32)}


def test_bev_bad_arguments(tmp_path: Path) -> None:
    result = runner.invoke(app, ["bev", str(tmp_path / "none.pcd")])
    assert isinstance(result.exception, CoopmapError) and "does not exist" in str(result.exception)
    write_points(tmp_path / "a.npy", np.zeros((3, 4), np.float32))
    result = runner.invoke(app, ["bev", str(tmp_path / "a.npy"), "--out", str(tmp_path / "a.jpg")])
    assert "--out must name a .png file" in str(result.exception)
    result = runner.invoke(app, ["bev", str(tmp_path / "a.npy"), "--config", "nonsense"])
    assert "no bev preset named 'nonsense'" in str(result.exception)


def test_shared_dir_env_override(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(SHARED_ENV, str(tmp_path))
    assert shared_dir() == tmp_path.resolve()
    monkeypatch.setenv(SHARED_ENV, str(tmp_path / "absent"))
    with pytest.raises(DatasetError, match=r"COOPMAP_SHARED=.*absent does not exist"):
        shared_dir()
    monkeypatch.delenv(SHARED_ENV)
    with pytest.raises(DatasetError, match=r"COOPMAP_SHARED is not set"):
        shared_dir()
    assert real_scans_dir() == package_dir() / "data" / "real"
    assert (real_scans_dir() / "xt32_office.pcd").is_file()
