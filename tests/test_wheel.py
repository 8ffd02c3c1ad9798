"""The product installs and runs anywhere: a wheel built from what a fresh clone holds.

These tests are the CI proof of a fresh clone (issue 15): they copy the files ``git``
would give a new user (tracked files plus new ones that are not ignored) into a
temporary folder with nothing beside it, and then

* build a wheel from that copy, check it holds the presets, the shipped model and the
  real scans, install it with ``pip install --target`` outside the repository and run
  ``coopmap map`` and ``coopmap detect`` from an unrelated working directory, with the
  installed package (not the source tree) on the path;
* run a CLI command from inside the copy, with ``COOPMAP_SHARED`` unset.

Neither needs the network: the wheel is built with the venv's setuptools
(``--no-build-isolation``) and installed without dependencies (they come from the venv).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[1]
PIP = (sys.executable, "-m", "pip")


def _map_out(folder: Path) -> list[str]:
    """``coopmap map`` output options: no GIF (cheap), into ``folder``."""
    return ["--no-gif", "--out", str(folder)]


pytestmark = pytest.mark.slow


def _clone_files() -> list[str]:
    """Repository-relative paths a fresh ``git clone`` of the working tree would hold."""
    if shutil.which("git") and (REPO / ".git").exists():
        out = subprocess.run(
            ["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"],
            cwd=REPO,
            capture_output=True,
            check=True,
        ).stdout
        return [p for p in out.decode().split("\0") if p and (REPO / p).is_file()]
    files = [REPO / "pyproject.toml", REPO / "README.md", *(REPO / "src").rglob("*")]
    return [str(p.relative_to(REPO)) for p in files if p.is_file() and "__pycache__" not in p.parts]


def _copy_clone(dest: Path, prefixes: tuple[str, ...]) -> Path:
    """Copy the clone's files under ``prefixes`` (plus pyproject.toml, README.md) to ``dest``."""
    for rel in _clone_files():
        if rel in ("pyproject.toml", "README.md") or rel.startswith(prefixes):
            target = dest / rel
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(REPO / rel, target)
    return dest


def _clean_env(**extra: str) -> dict[str, str]:
    """The environment of a new user: no development overrides, one BLAS thread."""
    env = {k: v for k, v in os.environ.items() if not k.startswith("COOPMAP_")}
    env.pop("PYTHONPATH", None)
    env["OPENBLAS_NUM_THREADS"] = "1"
    env.update(extra)
    return env


def _run(args: list[str], cwd: Path, env: dict[str, str], timeout: float = 280) -> str:
    """Run ``args``; its output (stdout). The timeout only guards against a hang: a loaded
    2-core machine takes minutes for what takes 10 s idle."""
    proc = subprocess.run(
        args, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout, check=False
    )
    assert proc.returncode == 0, f"{args} failed ({proc.returncode}):\n{proc.stdout}\n{proc.stderr}"
    return proc.stdout


@pytest.fixture(scope="module")
def installed(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A folder holding coopmap installed from a wheel built from a fresh clone's files."""
    root = tmp_path_factory.mktemp("wheel")
    clone = _copy_clone(root / "clone", ("src/",))
    dist = root / "dist"
    _run(
        [*PIP, "wheel", "-q", "--no-deps", "--no-build-isolation", "-w", str(dist), str(clone)],
        cwd=root,
        env=_clean_env(),
        timeout=280,
    )
    (wheel,) = dist.glob("coopmap-*.whl")
    target = root / "site"
    _run(
        [*PIP, "install", "-q", "--no-deps", "--target", str(target), str(wheel)],
        cwd=root,
        env=_clean_env(),
        timeout=280,
    )
    return target


def test_wheel_holds_presets_model_and_real_scans(installed: Path) -> None:
    (wheel,) = (installed.parent / "dist").glob("coopmap-*.whl")
    names = set(zipfile.ZipFile(wheel).namelist())
    src_pkg = REPO / "src" / "coopmap"
    for folder, pattern in (("configs", "*/*.yaml"), ("models", "*.pt"), ("data/real", "*.pcd")):
        expected = {f"coopmap/{p.relative_to(src_pkg)}" for p in (src_pkg / folder).glob(pattern)}
        assert expected, f"the source tree has no {folder}/{pattern}"
        assert expected <= names, f"missing from the wheel: {sorted(expected - names)}"
    assert "coopmap/configs/scenarios/paper1.yaml" in names
    assert "coopmap/models/coopmap_fast.pt" in names


def test_installed_wheel_maps_and_detects_outside_the_repository(
    installed: Path, tmp_path: Path
) -> None:
    work = tmp_path / "elsewhere"
    work.mkdir()
    deps = sysconfig.get_paths()["purelib"]  # the venv's site-packages: the dependencies
    env = _clean_env(PYTHONPATH=os.pathsep.join([str(installed), deps]))
    py = [sys.executable, "-m", "coopmap"]

    where = _run(
        [
            sys.executable,
            "-c",
            "import json, coopmap, coopmap.paths as p, coopmap.config as c;"
            "print(json.dumps([coopmap.__file__, str(p.models_dir()),"
            " str(p.real_scan('xt32_office.pcd')), str(c.preset_path('paper1', 'scenarios'))]))",
        ],
        cwd=work,
        env=env,
    )
    for path in json.loads(where.strip().splitlines()[-1]):
        assert Path(path).resolve().is_relative_to(installed.resolve()), path
        assert not Path(path).resolve().is_relative_to(REPO), path

    out = work / "map"
    _run(
        [
            *py,
            "map",
            "--scenario",
            "paper1",
            "--duration",
            "2",
            "--detector",
            "oracle",
            *_map_out(out),
        ],
        cwd=work,
        env=env,
    )
    assert isinstance(json.loads((out / "metrics.json").read_text()), dict)
    assert (out / "map_semantic.png").stat().st_size > 0 and (out / "tracks.csv").is_file()

    scans = work / "scans"  # the packaged real scan and a generated one
    scans.mkdir()
    shutil.copy2(installed / "coopmap" / "data" / "real" / "xt32_office.pcd", scans)
    rng = np.random.default_rng(0)
    floor = np.c_[rng.uniform(0, 20, (4000, 2)) - [0, 10], np.full(4000, -0.5), np.zeros(4000)]
    np.save(scans / "generated.npy", floor.astype(np.float32))
    det = work / "detect"
    _run([*py, "detect", str(scans), "--out", str(det), "--no-png"], cwd=work, env=env)
    assert {p.name for p in det.glob("*.txt")} == {"xt32_office.txt", "generated.txt"}
    for txt in det.glob("*.txt"):
        rows = [r.split() for r in txt.read_text().splitlines() if r.strip()]
        assert all(len(r) == 9 for r in rows), txt


def test_fresh_clone_runs_a_command_with_nothing_beside_it(tmp_path: Path) -> None:
    """The source tree alone (no ../shared, no COOPMAP_SHARED) runs a CLI command."""
    clone = _copy_clone(tmp_path / "clone", ("src/",))
    assert not (tmp_path / "shared").exists()
    deps = sysconfig.get_paths()["purelib"]
    env = _clean_env(PYTHONPATH=os.pathsep.join([str(clone / "src"), deps]))
    scan = clone / "src/coopmap/data/real/vlp16_office.pcd"
    out = _run(
        [sys.executable, "-m", "coopmap", "bev", "--out", str(tmp_path / "bev.png"), str(scan)],
        cwd=tmp_path,
        env=env,
    )
    assert "occupied cells" in out
    assert (tmp_path / "bev.png").stat().st_size > 0
