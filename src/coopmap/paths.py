"""Where things live: the repository, the shared data folder, the trained models.

The shared data (``shared/``: real scans, the paper) sit beside the repository as
``../shared`` (the repository is ``/work/main`` here; CI clones it elsewhere with
``shared/`` as a sibling folder). The environment variable ``COOPMAP_SHARED`` overrides it.
"""

from __future__ import annotations

import os
from pathlib import Path

from coopmap.errors import DatasetError

__all__ = ["SHARED_ENV", "models_dir", "repo_root", "shared_dir"]

SHARED_ENV = "COOPMAP_SHARED"


def repo_root() -> Path:
    """The repository's root folder (the one holding pyproject.toml)."""
    return Path(__file__).resolve().parents[2]


def shared_dir() -> Path:
    """The shared data folder: ``$COOPMAP_SHARED`` if set, else ``<repo>/../shared``.

    Raises:
        DatasetError: the folder does not exist (names the path and the variable).
    """
    env = os.environ.get(SHARED_ENV)
    path = Path(env).expanduser() if env else repo_root().parent / "shared"
    if not path.is_dir():
        raise DatasetError(
            f"shared data folder {path} does not exist; set {SHARED_ENV} to the folder "
            "that holds data/real (the real LiDAR scans)"
        )
    return path.resolve()


def models_dir() -> Path:
    """``<repo>/models``: trained weights and exported networks."""
    return repo_root() / "models"
