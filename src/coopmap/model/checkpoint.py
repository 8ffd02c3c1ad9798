"""One self-describing weights file: the model config, the state dict and metadata.

Layout (a ``torch.save`` dict, loadable with ``weights_only=True``)::

    {"format": "coopmap-model", "version": 1, "config": ModelConfig as JSON dict,
     "state_dict": {...}, "meta": {"epoch": ..., "metrics": ..., ...}}

A file may also be that ``torch.save`` archive compressed with gzip (``compress=True``;
the shipped model is, to stay under 25 MB); :func:`read_checkpoint` tells by the magic.
"""

from __future__ import annotations

import gzip
import io
from pathlib import Path
from typing import Any

import torch

from coopmap.config import CONFIG_DIR, config_from_dict
from coopmap.errors import ModelError
from coopmap.model.config import ModelConfig
from coopmap.model.net import CoopNet, build_model_from_config

__all__ = ["default_weights_path", "load_checkpoint", "read_checkpoint", "save_checkpoint"]

FORMAT = "coopmap-model"
VERSION = 1
_GZIP_MAGIC = b"\x1f\x8b"


def default_weights_path() -> Path:
    """The shipped model: ``coopmap_fast.pt`` in :func:`coopmap.paths.models_dir`."""
    from coopmap.paths import models_dir

    return models_dir() / "coopmap_fast.pt"


def save_checkpoint(
    path: str | Path, model: CoopNet, half: bool = False, compress: bool = False, **meta: Any
) -> None:
    """Write ``model`` (config + state dict) and ``meta`` (plain Python values) to ``path``.

    ``half=True`` stores floating-point tensors as float16 (half the size);
    :func:`load_checkpoint` turns them back into float32. ``compress=True`` gzips the
    archive (about 8 % smaller for float16 weights).
    """
    state = {k: v.detach().cpu() for k, v in model.state_dict().items()}
    if half:
        state = {k: v.half() if v.is_floating_point() else v for k, v in state.items()}
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    payload = {
        "format": FORMAT,
        "version": VERSION,
        "config": model.config.model_dump(mode="json"),
        "state_dict": state,
        "meta": meta,
    }
    if compress:
        buffer = io.BytesIO()
        torch.save(payload, buffer)
        with gzip.open(path, "wb", compresslevel=9) as f:
            f.write(buffer.getvalue())
    else:
        torch.save(payload, path)


def read_checkpoint(path: str | Path) -> dict[str, Any] | None:
    """The raw checkpoint dict of a coopmap file, or None for another state dict.

    Raises:
        ModelError: the file is missing or cannot be read by ``torch.load``.
    """
    p = Path(path)
    if not p.is_file():
        raise ModelError(f"weights file {p} does not exist")
    try:
        with p.open("rb") as f:
            gzipped = f.read(2) == _GZIP_MAGIC
        source: Any = io.BytesIO(gzip.decompress(p.read_bytes())) if gzipped else p
        data = torch.load(source, map_location="cpu", weights_only=True)
    except Exception as err:  # torch raises several types for corrupt files
        raise ModelError(f"cannot read weights file {p}: {err}") from None
    if isinstance(data, dict) and data.get("format") == FORMAT:
        if data.get("version") != VERSION:
            raise ModelError(
                f"weights file {p} has format version {data.get('version')!r}, expected {VERSION}"
            )
        return data
    return None


def load_checkpoint(
    path: str | Path, map_location: str | torch.device = "cpu"
) -> tuple[CoopNet, dict[str, Any]]:
    """Rebuild the model saved in ``path``; return it (eval mode, float32) and its meta dict.

    Raises:
        ModelError: missing or unreadable file, not a coopmap checkpoint, or weights
            that do not fit the stored config.
    """
    data = read_checkpoint(path)
    if data is None:
        raise ModelError(f"{path} is not a coopmap checkpoint (no 'format': {FORMAT!r} entry)")
    config = config_from_dict(ModelConfig, data["config"], source=f"{path} [config]")
    model = build_model_from_config(config.model_copy(update={"backbone_weights": None}))
    state = {k: v.float() if v.is_floating_point() else v for k, v in data["state_dict"].items()}
    try:
        model.load_state_dict(state)
    except RuntimeError as err:
        raise ModelError(f"weights in {path} do not fit their config: {err}") from None
    model.config = config
    return model.to(map_location).eval(), dict(data.get("meta", {}))
