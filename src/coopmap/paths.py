"""Where things live: the packaged presets, the shipped models, the real example scans.

Everything the product needs ships inside the package (``coopmap/configs``,
``coopmap/models``, ``coopmap/data/real``), so a wheel installed anywhere works. Two
environment variables override the packaged folders:

* ``COOPMAP_MODELS``: a folder holding ``coopmap_fast.pt`` (and other weights);
* ``COOPMAP_SHARED``: a development data folder with ``data/real`` (the real scans).
"""

from __future__ import annotations

import os
from importlib import resources
from pathlib import Path

from coopmap.errors import DatasetError

__all__ = [
    "MODELS_ENV",
    "SHARED_ENV",
    "models_dir",
    "package_dir",
    "real_scan",
    "real_scans_dir",
    "repo_root",
    "shared_dir",
]

SHARED_ENV = "COOPMAP_SHARED"
MODELS_ENV = "COOPMAP_MODELS"


def package_dir() -> Path:
    """The installed ``coopmap`` package folder."""
    return Path(str(resources.files("coopmap")))


def repo_root() -> Path:
    """The source checkout's root (holding pyproject.toml); only meaningful in a checkout."""
    return Path(__file__).resolve().parents[2]


def shared_dir() -> Path:
    """The development data folder named by ``$COOPMAP_SHARED``.

    Raises:
        DatasetError: the variable is unset or names no folder (names the path).
    """
    env = os.environ.get(SHARED_ENV)
    if not env:
        raise DatasetError(f"{SHARED_ENV} is not set; it names a folder holding data/real")
    path = Path(env).expanduser()
    if not path.is_dir():
        raise DatasetError(f"{SHARED_ENV}={env!r}: folder {path} does not exist")
    return path.resolve()


def real_scans_dir() -> Path:
    """The real example scans: ``$COOPMAP_SHARED/data/real`` if set, else the packaged ones."""
    if os.environ.get(SHARED_ENV):
        return shared_dir() / "data" / "real"
    return package_dir() / "data" / "real"


def real_scan(name: str) -> Path:
    """Path of the real scan ``name`` (e.g. ``"xt32_office.pcd"``).

    Raises:
        DatasetError: no such scan (lists the ones there are).
    """
    folder = real_scans_dir()
    path = folder / name
    if not path.is_file():
        have = sorted(p.name for p in folder.glob("*.pcd")) if folder.is_dir() else []
        raise DatasetError(f"no real scan {name!r} in {folder}; there are {have}")
    return path


def models_dir() -> Path:
    """Trained weights: ``$COOPMAP_MODELS`` if set, else the package's ``models`` folder.

    Raises:
        DatasetError: ``$COOPMAP_MODELS`` names no folder.
    """
    env = os.environ.get(MODELS_ENV)
    if env:
        path = Path(env).expanduser()
        if not path.is_dir():
            raise DatasetError(f"{MODELS_ENV}={env!r}: folder {path} does not exist")
        return path
    return package_dir() / "models"
