"""Fixtures of the I/O tests: the folder of the real scans."""

from __future__ import annotations

from pathlib import Path

import pytest

from coopmap.paths import real_scans_dir


@pytest.fixture(scope="session")
def real_dir() -> Path:
    return real_scans_dir()
