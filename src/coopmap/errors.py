"""The exception hierarchy of coopmap.

Library code raises these with the offending value in the message; only the CLI
turns them into exit codes (one line on stderr, exit 2: :func:`coopmap.cli.run`). Every
class also derives from the builtin it refines (``ValueError`` or ``RuntimeError``), so
``except ValueError`` keeps working. Inside pydantic validators plain ``ValueError`` is
right: the config loaders turn the resulting ``ValidationError`` into a
:class:`ConfigError` naming the file, field and value.
"""

from __future__ import annotations

__all__ = [
    "BagError",
    "ConfigError",
    "CoopmapError",
    "DatasetError",
    "InputError",
    "MappingError",
    "ModelError",
    "PointCloudError",
    "ScenarioError",
    "SimulationError",
    "file_problem",
]


class CoopmapError(Exception):
    """Base class of every error coopmap raises on purpose."""


class InputError(CoopmapError, ValueError):
    """An array or value handed to a library function has the wrong shape, dtype, frame or
    range (names the argument and what it got): boxes, poses, class ids, images, grids."""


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


def file_problem(path: object) -> str | None:
    """Why ``path`` cannot be read as a regular file, in words (None when it can).

    Tells a missing path from a dangling symbolic link, a directory, a FIFO, a socket or a
    device, so an error says what the path is rather than "does not exist".
    """
    import os
    import stat
    from pathlib import Path

    p = Path(str(path))
    try:
        mode = p.stat().st_mode
    except FileNotFoundError:
        if p.is_symlink():
            return f"is a dangling symbolic link (to {os.readlink(p)}, which does not exist)"
        return "does not exist"
    except OSError as err:
        return f"cannot be opened: {err.strerror}"
    if stat.S_ISREG(mode):
        return None
    kinds = {
        stat.S_ISDIR: "a directory",
        stat.S_ISFIFO: "a FIFO (named pipe)",
        stat.S_ISSOCK: "a socket",
        stat.S_ISCHR: "a character device",
        stat.S_ISBLK: "a block device",
    }
    kind = next((name for test, name in kinds.items() if test(mode)), "not a regular file")
    return f"is {kind}, not a regular file"
