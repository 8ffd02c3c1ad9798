"""CoopNet: backbone -> keypoint FPN -> detection head, plus a segmentation head
(the authors' FCN-8s on the backbone, or a small head on the FPN)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import torch
from torch import nn

from coopmap.errors import ModelError
from coopmap.model.backbone import ResNetBackbone
from coopmap.model.config import ModelConfig, load_model_config
from coopmap.model.heads import (
    AXIS_OUTPUT,
    DETECTION_OUTPUTS,
    DetectionHead,
    FPNSegmentationHead,
    SegmentationHead,
)
from coopmap.model.neck import KeypointFPN

__all__ = ["OUTPUT_NAMES", "CoopNet", "build_model", "build_model_from_config"]

OUTPUT_NAMES: tuple[str, ...] = ("hm_cen", "cen_offset", "direction", "z_coor", "dim", "seg")
"""Keys of the model's output dict, in this order (also the ONNX output names); a model
with ``yaw_axis`` returns ``axis`` after them (:attr:`CoopNet.output_names`)."""


class CoopNet(nn.Module):
    """The multi-task BEV network, composed by constructor injection.

    ``forward(bev)`` takes a (B, 3, H, W) float BEV (H, W multiples of 32) and returns,
    in train and eval mode alike, a dict of (B, C, H/4, W/4) float tensors:

    - ``hm_cen`` (14): class-centre heatmap **logits** (apply sigmoid for scores);
    - ``cen_offset`` (2): sub-cell centre offset (row, col) in output cells;
    - ``direction`` (2): (sin, cos) of yaw;
    - ``z_coor`` (1): box-centre z, m, sensor frame;
    - ``dim`` (3): log of (w, l, h) in metres;
    - ``seg`` (15): segmentation logits (0 background, class id + 1);
    - ``axis`` (2, only with ``config.yaw_axis``): (sin, cos) of 2 yaw.
    """

    def __init__(
        self,
        backbone: ResNetBackbone,
        neck: KeypointFPN,
        det_head: DetectionHead,
        seg_head: SegmentationHead | FPNSegmentationHead,
        config: ModelConfig | None = None,
    ) -> None:
        super().__init__()
        self.backbone = backbone
        self.neck = neck
        self.det_head = det_head
        self.seg_head = seg_head
        self.config = config if config is not None else ModelConfig()

    def forward(self, bev: torch.Tensor) -> dict[str, torch.Tensor]:
        """(B, 3, H, W) -> {name: (B, C, H/4, W/4)}; see the class docstring."""
        _check_input(bev)
        size = (bev.shape[-2] // 4, bev.shape[-1] // 4)
        c1, c2, c3, c4 = self.backbone(bev)
        feats = self.neck((c1, c2, c3, c4))
        out: dict[str, torch.Tensor] = self.det_head(feats, size)
        if isinstance(self.seg_head, FPNSegmentationHead):
            out["seg"] = self.seg_head(feats[1], feats[2], size)
        else:
            out["seg"] = self.seg_head(c2, c3, c4, size)
        if "axis" in out:
            out["axis"] = out.pop("axis")  # after seg: the six outputs keep their order
        return out

    @property
    def output_names(self) -> tuple[str, ...]:
        """Keys of :meth:`forward`'s dict in order: OUTPUT_NAMES, then ``axis`` if any."""
        return OUTPUT_NAMES + (("axis",) if "axis" in self.det_head.outputs else ())

    def parameter_split(self) -> dict[str, int]:
        """Trainable parameters per part: backbone, fusion (neck), heads, segmentation, total."""

        def count(m: nn.Module) -> int:
            return sum(p.numel() for p in m.parameters() if p.requires_grad)

        split = {
            "backbone": count(self.backbone),
            "fusion": count(self.neck),
            "heads": count(self.det_head),
            "segmentation": count(self.seg_head),
        }
        split["total"] = count(self)
        return split


def _check_input(bev: torch.Tensor) -> None:
    tracing = torch.jit.is_tracing()  # type: ignore[attr-defined,no-untyped-call,unused-ignore]
    if tracing or torch.compiler.is_compiling():
        return
    if bev.dim() != 4:
        raise ModelError(f"BEV input must be (B, 3, H, W), got shape {tuple(bev.shape)}")
    _, c, h, w = bev.shape
    if c != 3:
        raise ModelError(f"BEV input must have 3 channels (intensity, height, density), got {c}")
    if h % 32 or w % 32:
        raise ModelError(f"BEV input size must be a multiple of 32, got {h}x{w}")


def build_model_from_config(config: ModelConfig) -> CoopNet:
    """Build a randomly initialised :class:`CoopNet` from ``config``."""
    backbone = ResNetBackbone(config.backbone, weights=config.backbone_weights)
    neck = KeypointFPN(backbone.channels)
    outputs = {**DETECTION_OUTPUTS, **(AXIS_OUTPUT if config.yaw_axis else {})}
    det_head = DetectionHead(neck.channels, head_channels=config.head_channels, outputs=outputs)
    _, c2, c3, c4 = backbone.channels
    seg_head: SegmentationHead | FPNSegmentationHead
    if config.seg_head == "fpn":
        _, f2, f3 = neck.channels
        seg_head = FPNSegmentationHead((f2, f3), config.seg_channels, dropout=config.seg_dropout)
    else:
        seg_head = SegmentationHead((c2, c3, c4), dropout=config.seg_dropout)
    return CoopNet(backbone, neck, det_head, seg_head, config)


def build_model(
    preset: str | Path = "paper", weights: str | Path | None = None, **overrides: Any
) -> CoopNet:
    """Build the network of a preset (name or YAML path), with config overrides.

    Args:
        preset: ``"paper"``, ``"fast"``, or a path to a ModelConfig YAML file.
        weights: optional local file: a coopmap checkpoint (its state dict is loaded
            into the model, whose config must match) or a torchvision ResNet state dict
            (loaded into the backbone).
        overrides: ModelConfig fields, e.g. ``geometry=BEVGeometry(rows=128, cols=128)``.

    Raises:
        ConfigError: unknown preset or invalid override. ModelError: bad weights file.
    """
    config = load_model_config(preset, **overrides)
    if weights is None:
        return build_model_from_config(config)
    from coopmap.model.checkpoint import read_checkpoint

    ckpt = read_checkpoint(weights)
    if ckpt is None:  # not a coopmap checkpoint: a backbone state dict
        return build_model_from_config(config.model_copy(update={"backbone_weights": str(weights)}))
    model = build_model_from_config(config)
    try:
        model.load_state_dict({k: v.float() for k, v in ckpt["state_dict"].items()})
    except RuntimeError as err:
        raise ModelError(f"weights {weights} do not fit preset {preset!r}: {err}") from None
    return model
