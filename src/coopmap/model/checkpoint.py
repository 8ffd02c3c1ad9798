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

from coopmap.config import config_from_dict
from coopmap.errors import ModelError
from coopmap.model.config import ModelConfig
from coopmap.model.net import CoopNet, build_model_from_config

__all__ = [
    "config_mismatch",
    "default_weights_path",
    "load_checkpoint",
    "load_state_dict_checked",
    "read_checkpoint",
    "save_checkpoint",
]

FORMAT = "coopmap-model"
VERSION = 1
_GZIP_MAGIC = b"\x1f\x8b"
_ZIP_MAGIC = b"PK\x03\x04"  # torch.save's archive
_PICKLE_MAGIC = b"\x80"  # torch.save's legacy format (a pickle, protocol >= 2)
MAX_UNCOMPRESSED = 4 << 30
"""Largest gunzipped checkpoint read, bytes (the paper model is a few hundred MB)."""


def _reason(err: BaseException) -> str:
    text = str(err).strip().splitlines()[0] if str(err).strip() else ""
    text = text if len(text) <= 200 else text[:197] + "..."
    return f"{type(err).__name__}: {text}" if text else type(err).__name__


def _gunzip(p: Path) -> bytes:
    """The gunzipped content of ``p``, at most :data:`MAX_UNCOMPRESSED` bytes."""
    import zlib

    out = io.BytesIO()
    inflater = zlib.decompressobj(16 + zlib.MAX_WBITS)
    with p.open("rb") as f:
        while chunk := f.read(1 << 20):
            out.write(inflater.decompress(chunk, MAX_UNCOMPRESSED + 1 - out.tell()))
            if out.tell() > MAX_UNCOMPRESSED or inflater.unconsumed_tail:
                raise ModelError(
                    f"weights file {p} unpacks to more than {MAX_UNCOMPRESSED >> 30} GiB"
                )
    if not inflater.eof:
        raise ModelError(f"cannot read weights file {p}: a truncated gzip file")
    return out.getvalue()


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
        ModelError: the path is missing or not a regular file, the file is empty, is not
            a torch.save archive (text, ONNX ...), or is damaged or truncated.
    """
    from coopmap.errors import file_problem

    p = Path(path)
    problem = file_problem(p)
    if problem is not None:
        raise ModelError(f"weights file {p} {problem}")
    try:
        with p.open("rb") as f:
            head = f.read(16)
        if not head:
            raise ModelError(f"cannot read weights file {p}: it is empty (0 bytes)")
        source: Any = p
        if head.startswith(_GZIP_MAGIC):
            source = io.BytesIO(_gunzip(p))
            head = source.getvalue()[:16]
        if not head.startswith((_ZIP_MAGIC, _PICKLE_MAGIC)):
            raise ModelError(
                f"cannot read weights file {p}: not a PyTorch checkpoint (it starts with {head!r}; "
                "a torch.save archive starts with b'PK')"
            )
        data = torch.load(source, map_location="cpu", weights_only=True)
    except ModelError:
        raise
    except (Exception, RecursionError) as err:  # torch raises several types for corrupt files
        raise ModelError(
            f"cannot read weights file {p} (damaged or truncated?): {_reason(err)}"
        ) from None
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
    load_state_dict_checked(model, state, f"weights in {path} do not fit their config")
    model.config = config
    return model.to(map_location).eval(), dict(data.get("meta", {}))


def load_state_dict_checked(model: torch.nn.Module, state: dict[str, Any], what: str) -> None:
    """``model.load_state_dict(state)``; a mismatch raises ModelError starting with ``what``
    and counting the missing, unexpected and reshaped tensors (naming the first one),
    instead of torch's message that lists every key."""
    try:
        model.load_state_dict(state)
        return
    except (RuntimeError, KeyError, TypeError, AttributeError):
        pass
    own = model.state_dict()
    missing = [k for k in own if k not in state]
    unexpected = [k for k in state if k not in own]
    reshaped = [k for k in own if k in state and getattr(state[k], "shape", None) != own[k].shape]
    parts = []
    if missing:
        parts.append(f"{len(missing)} tensors missing (first {missing[0]})")
    if unexpected:
        parts.append(f"{len(unexpected)} unexpected (first {unexpected[0]})")
    if reshaped:
        k = reshaped[0]
        got = tuple(getattr(state[k], "shape", ()))
        parts.append(
            f"{len(reshaped)} of another shape (first {k}: {got} vs {tuple(own[k].shape)})"
        )
    raise ModelError(f"{what}: " + ("; ".join(parts) or "the state dict does not load"))


def config_mismatch(checkpoint: dict[str, Any], config: ModelConfig) -> str | None:
    """How the model config stored in ``checkpoint`` differs from ``config`` (the
    differing top-level fields, values cut short), or None when they are equal."""
    from coopmap.config import short_repr

    stored = checkpoint.get("config") or {}
    wanted = config.model_dump(mode="json")
    keys = [k for k in wanted if k != "backbone_weights" and stored.get(k) != wanted[k]]
    if not keys:
        return None
    return ", ".join(
        f"{k} {short_repr(stored.get(k), 60)} vs {short_repr(wanted[k], 60)}" for k in keys[:4]
    )
