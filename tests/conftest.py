"""Fixtures shared by the whole suite (folder-specific ones live in each folder's conftest).

Every fixture builds what it needs in a temporary folder; none reads anything outside
the repository (the real scans are package data: :func:`coopmap.paths.real_scan`).
"""

from __future__ import annotations

import pytest

LIGHT_LIDAR_YAML = (
    "name: xt32_light\nchannels: 32\nvertical_min: -16\nvertical_max: 15\nazimuth_steps: 1000\n"
)


@pytest.fixture(scope="session")
def light_lidar(tmp_path_factory: pytest.TempPathFactory) -> str:
    """Path of an XT-32 profile with half the azimuth steps (1000): keeps scenario tests cheap."""
    p = tmp_path_factory.mktemp("lidar") / "xt32_light.yaml"
    p.write_text(LIGHT_LIDAR_YAML)
    return str(p)
