"""Fixtures of the map-builder tests: a small hall and a builder on it."""

from __future__ import annotations

import pytest

from coopmap.mapping import MapBuilder, StaticMap


@pytest.fixture
def hall() -> StaticMap:
    """A 12 x 8 m free hall with its origin at (-1, -1)."""
    return StaticMap.empty(12.0, 8.0, origin=(-1.0, -1.0))


@pytest.fixture
def builder(hall: StaticMap) -> MapBuilder:
    return MapBuilder(hall)
