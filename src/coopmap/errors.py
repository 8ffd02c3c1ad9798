"""The exception hierarchy of coopmap.

Library code raises these with the offending value in the message; only the CLI
turns them into exit codes.
"""

from __future__ import annotations

__all__ = [
    "BagError",
    "ConfigError",
    "CoopmapError",
    "DatasetError",
    "MappingError",
    "ModelError",
    "PointCloudError",
    "ScenarioError",
    "SimulationError",
]


class CoopmapError(Exception):
    """Base class of every error coopmap raises on purpose."""


class ConfigError(CoopmapError, ValueError):
    """A configuration file or value is invalid (names the file, field and value)."""


class PointCloudError(CoopmapError, ValueError):
    """A point-cloud file or message cannot be read or written."""


class DatasetError(CoopmapError, ValueError):
    """A dataset directory or sample is missing or malformed."""


class SimulationError(CoopmapError, RuntimeError):
    """The LiDAR simulator or scene sampler cannot do what was asked."""


class ModelError(CoopmapError, ValueError):
    """A model preset, weights file or input tensor is invalid."""


class MappingError(CoopmapError, ValueError):
    """The map builder received input it cannot use."""


class ScenarioError(CoopmapError, ValueError):
    """A scenario file or detection source is invalid."""


class BagError(CoopmapError, ValueError):
    """A rosbag2 file cannot be read, written or merged."""
