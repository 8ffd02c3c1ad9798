"""coopmap detect on a folder: distinct outputs per file, bad files reported, exit 2 at the end."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
import torch

from coopmap.bev.geometry import BEVGeometry
from coopmap.cli import main
from coopmap.cli.detect import file_scans, scan_files, scan_names
from coopmap.errors import PointCloudError
from coopmap.model import build_model, save_checkpoint


def _points(n: int = 500, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.c_[rng.uniform(-5, 5, (n, 2)), np.full(n, -0.5), np.zeros(n)].astype(np.float32)


def test_scan_names_are_unique(tmp_path: Path) -> None:
    paths = [tmp_path / n for n in ("a.bin", "s.bin", "s.npy", "t.pcd", "u.pcd.bin")]
    assert scan_names(paths) == ["a", "s.bin", "s.npy", "t", "u.pcd"]
    with pytest.raises(PointCloudError, match="several scans would write the same outputs"):
        scan_names([tmp_path / "x" / "s.bin", tmp_path / "y" / "s.bin"])


def test_fifo_and_dangling_link_are_named(tmp_path: Path) -> None:
    os.mkfifo(tmp_path / "f.bin")
    (tmp_path / "l.bin").symlink_to(tmp_path / "nowhere.bin")
    with pytest.raises(PointCloudError, match=r"f\.bin is a FIFO \(named pipe\)"):
        scan_files(tmp_path / "f.bin")
    with pytest.raises(PointCloudError, match=r"l\.bin is a dangling symbolic link"):
        scan_files(tmp_path / "l.bin")
    with pytest.raises(PointCloudError, match=r"nope\.bin does not exist"):
        scan_files(tmp_path / "nope.bin")
    _points().tofile(tmp_path / "ok.bin")
    files = scan_files(tmp_path)  # listed, so that the batch reports them
    assert [p.name for p in files] == ["f.bin", "l.bin", "ok.bin"]
    failures: list[tuple[str, str]] = []
    got = list(file_scans(files, failures))
    assert [name for name, _ in got] == ["ok"]
    assert [name for name, _ in failures] == ["f", "l"]
    with pytest.raises(PointCloudError):
        list(file_scans(files))  # without a failures list the first error is raised


def test_cli_detect_folder_goes_on_and_exits_2(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    torch.manual_seed(0)
    save_checkpoint(tmp_path / "w.pt", build_model("fast", geometry=BEVGeometry(rows=64, cols=64)))
    scans = tmp_path / "scans"
    scans.mkdir()
    _points(seed=1).tofile(scans / "s.bin")
    np.save(scans / "s.npy", _points(300, seed=2))
    (scans / "bad.bin").write_bytes(b"\0" * 7)
    _points(seed=3).tofile(scans / "z.bin")
    out = tmp_path / "out"
    argv = ["detect", str(scans), "--weights", str(tmp_path / "w.pt"), "--out", str(out)]
    with pytest.raises(SystemExit) as exc:
        main([*argv, "--no-png"])
    assert exc.value.code == 2
    err = " ".join(capsys.readouterr().err.split())
    assert "1 of 4 scans failed" in err and "first: bad:" in err
    assert sorted(p.name for p in out.glob("*.txt")) == ["s.bin.txt", "s.npy.txt", "z.txt"]
