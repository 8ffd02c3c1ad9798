"""Fixtures of the BEV tests: the packaged real scans."""

from __future__ import annotations

import numpy as np
import pytest

from coopmap.io import read_points
from coopmap.paths import real_scan


@pytest.fixture(scope="session")
def xt32_points() -> np.ndarray:
    return read_points(real_scan("xt32_office.pcd"))
