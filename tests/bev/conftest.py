"""Fixtures of the BEV tests: the real scans from the shared data folder."""

from __future__ import annotations

import numpy as np
import pytest

from coopmap.errors import DatasetError
from coopmap.io import read_points
from coopmap.paths import shared_dir


@pytest.fixture(scope="session")
def xt32_points() -> np.ndarray:
    try:
        return read_points(shared_dir() / "data" / "real" / "xt32_office.pcd")
    except DatasetError as err:
        pytest.skip(str(err))
