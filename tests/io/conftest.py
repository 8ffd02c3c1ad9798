"""Fixtures of the I/O tests: the folder of the real scans."""

from __future__ import annotations

from pathlib import Path

import pytest

from coopmap.errors import DatasetError
from coopmap.paths import shared_dir


@pytest.fixture(scope="session")
def real_dir() -> Path:
    try:
        return shared_dir() / "data" / "real"
    except DatasetError as err:
        pytest.skip(str(err))
