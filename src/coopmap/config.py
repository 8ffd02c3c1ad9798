"""Typed configuration: strict pydantic models loaded from YAML presets.

Every model derives from :class:`StrictModel` (unknown keys rejected at every level).
:func:`load_config` reads a YAML file into a model and raises :class:`ConfigError`
naming the file, the field path and the bad value.
"""

from __future__ import annotations

import reprlib
from importlib import resources
from pathlib import Path
from typing import Any, TypeVar

import yaml
from pydantic import BaseModel, ConfigDict, ValidationError

from coopmap.errors import ConfigError, CoopmapError

__all__ = [
    "MAX_CONFIG_BYTES",
    "MAX_CONFIG_NODES",
    "StrictModel",
    "config_from_dict",
    "load_config",
    "preset_path",
    "read_text_file",
    "short_repr",
]

M = TypeVar("M", bound=BaseModel)

CONFIG_DIR = Path(str(resources.files("coopmap"))) / "configs"
"""The presets shipped inside the package (``coopmap/configs/<kind>/<name>.yaml``)."""

MAX_CONFIG_BYTES = 4 << 20
"""Largest configuration file read, bytes (presets are a few kB)."""
MAX_CONFIG_NODES = 200_000
"""Most values (scalars, lists, mappings) a configuration may hold once YAML aliases are
expanded; a "billion laughs" alias bomb stops here instead of growing without bound."""
MAX_SHOWN = 200
"""Longest value or field path shown in an error message, characters."""

_REPR = reprlib.Repr()
_REPR.maxlevel, _REPR.maxlist, _REPR.maxtuple, _REPR.maxdict = 3, 6, 6, 6
_REPR.maxstring, _REPR.maxother, _REPR.maxlong = MAX_SHOWN, MAX_SHOWN, 40


def short_repr(value: Any, limit: int = MAX_SHOWN) -> str:
    """``repr(value)`` bounded in time and length: nested containers are elided (reprlib)
    and the text is cut to ``limit`` characters (``...`` marks a cut)."""
    text = _REPR.repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _cut(text: str, limit: int = MAX_SHOWN) -> str:
    return text if len(text) <= limit else text[: limit - 3] + "..."


class StrictModel(BaseModel):
    """Base of every configuration model: unknown keys are errors, values are validated,
    NaN and infinite floats are rejected (no configuration value means them)."""

    model_config = ConfigDict(extra="forbid", validate_assignment=True, allow_inf_nan=False)


def _format_errors(err: ValidationError, source: str, max_errors: int = 20) -> str:
    """One line per error (at most ``max_errors``): field path, reason, the value cut short."""
    errors = err.errors(include_url=False)
    lines = [f"invalid configuration in {_cut(source)}:"]
    for e in errors[:max_errors]:
        loc = _cut(".".join(str(p) for p in e["loc"]) or "<root>")
        value = e.get("input")
        shown = "" if isinstance(value, dict) else f" (got {short_repr(value)})"
        if e["type"] == "extra_forbidden":
            lines.append(f"  {loc}: unknown key{shown}")
        else:
            lines.append(f"  {loc}: {_cut(str(e['msg']), 2 * MAX_SHOWN)}{shown}")
    if len(errors) > max_errors:
        lines.append(f"  ... and {len(errors) - max_errors} more errors")
    return "\n".join(lines)


def _check_size(data: Any, source: str, max_nodes: int = MAX_CONFIG_NODES) -> None:
    """Raise ConfigError when ``data`` holds more than ``max_nodes`` values with shared
    (aliased) containers counted once per use; stops counting at the limit, so an alias
    bomb or a self-referencing alias is rejected in bounded time."""
    stack, count = [data], 0
    while stack:
        node = stack.pop()
        count += 1
        if count > max_nodes:
            raise ConfigError(
                f"{_cut(source)}: more than {max_nodes} values once YAML aliases are expanded "
                "(an alias bomb or a recursive alias?)"
            )
        if isinstance(node, dict):
            stack.extend(node.keys())
            stack.extend(node.values())
        elif isinstance(node, list | tuple | set):
            stack.extend(node)


def config_from_dict(model: type[M], data: dict[str, Any] | None, source: str = "<dict>") -> M:
    """Validate ``data`` into ``model``; raise ConfigError naming ``source``, field and value."""
    _check_size(data, source)
    try:
        return model.model_validate(data or {})
    except ValidationError as err:
        raise ConfigError(_format_errors(err, source)) from None


def preset_path(name: str, kind: str) -> Path:
    """Path of the packaged YAML preset ``<kind>/<name>.yaml`` (raises ConfigError if absent)."""
    p = CONFIG_DIR / kind / f"{name}.yaml"
    if p.is_file():
        return p
    raise ConfigError(f"no {kind} preset named {name!r} (looked for configs/{kind}/{name}.yaml)")


def read_text_file(
    path: Path, max_bytes: int, what: str, error: type[CoopmapError] = ConfigError
) -> str:
    """The UTF-8 text of a small file (a configuration, a label file), read in bounded memory.

    Args:
        path: the file.
        max_bytes: the largest size accepted, bytes (a larger file is not what ``what`` says).
        what: what the file should be, for the messages ("label file").
        error: the error class raised.

    Raises:
        error: the file cannot be read (the OS reason), is larger than ``max_bytes``, or is
            not UTF-8 text (the first bad byte); each message names ``path``.
    """
    try:
        with path.open("rb") as f:
            raw = f.read(max_bytes + 1)
    except OSError as err:
        raise error(f"cannot read {what} {path}: {err.strerror}") from None
    if len(raw) > max_bytes:
        raise error(f"{what} {path} is larger than {max_bytes >> 20} MiB")
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as err:
        raise error(f"{path} is not a text {what} (byte {err.start} is not UTF-8)") from None


def load_config(model: type[M], path: str | Path) -> M:
    """Load the YAML file ``path`` into ``model``.

    Raises:
        ConfigError: the file is missing, is not YAML, is not a mapping, or a field is
            unknown or invalid; the message names the file, the field and the value.
    """
    p = Path(path)
    text = read_text_file(p, MAX_CONFIG_BYTES, "configuration file")
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as err:
        raise ConfigError(f"{p} is not valid YAML: {_cut(str(err), 4 * MAX_SHOWN)}") from None
    except RecursionError:
        raise ConfigError(f"{p}: YAML nested too deeply") from None
    if data is not None and not isinstance(data, dict):
        raise ConfigError(f"{p}: top level must be a mapping, got {type(data).__name__}")
    return config_from_dict(model, data, source=str(p))
