"""Typed configuration: strict pydantic models loaded from YAML presets.

Every model derives from :class:`StrictModel` (unknown keys rejected at every level).
:func:`load_config` reads a YAML file into a model and raises :class:`ConfigError`
naming the file, the field path and the bad value.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path
from typing import Any, TypeVar

import yaml
from pydantic import BaseModel, ConfigDict, ValidationError

from coopmap.errors import ConfigError

__all__ = ["StrictModel", "config_from_dict", "load_config", "preset_path"]

M = TypeVar("M", bound=BaseModel)

CONFIG_DIR = Path(str(resources.files("coopmap"))) / "configs"
"""The presets shipped inside the package (``coopmap/configs/<kind>/<name>.yaml``)."""


class StrictModel(BaseModel):
    """Base of every configuration model: unknown keys are errors, values are validated."""

    model_config = ConfigDict(extra="forbid", validate_assignment=True)


def _format_errors(err: ValidationError, source: str) -> str:
    lines = [f"invalid configuration in {source}:"]
    for e in err.errors():
        loc = ".".join(str(p) for p in e["loc"]) or "<root>"
        value = e.get("input")
        shown = "" if isinstance(value, dict) else f" (got {value!r})"
        if e["type"] == "extra_forbidden":
            lines.append(f"  {loc}: unknown key{shown}")
        else:
            lines.append(f"  {loc}: {e['msg']}{shown}")
    return "\n".join(lines)


def config_from_dict(model: type[M], data: dict[str, Any] | None, source: str = "<dict>") -> M:
    """Validate ``data`` into ``model``; raise ConfigError naming ``source``, field and value."""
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


def load_config(model: type[M], path: str | Path) -> M:
    """Load the YAML file ``path`` into ``model``.

    Raises:
        ConfigError: the file is missing, is not YAML, is not a mapping, or a field is
            unknown or invalid; the message names the file, the field and the value.
    """
    p = Path(path)
    try:
        text = p.read_text()
    except OSError as err:
        raise ConfigError(f"cannot read configuration file {p}: {err.strerror}") from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as err:
        raise ConfigError(f"{p} is not valid YAML: {err}") from None
    if data is not None and not isinstance(data, dict):
        raise ConfigError(f"{p}: top level must be a mapping, got {type(data).__name__}")
    return config_from_dict(model, data, source=str(p))
