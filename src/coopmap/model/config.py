"""Configuration of the multi-task BEV network and of its loss.

A preset is a YAML file ``configs/model/<name>.yaml`` holding a :class:`ModelConfig`;
``paper`` is the authors' network (ResNet-50, 608 x 608 input), ``fast`` the CPU one.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Literal

from pydantic import Field, model_validator

from coopmap.bev.geometry import BEVGeometry
from coopmap.config import StrictModel, config_from_dict, load_config, preset_path

__all__ = ["LossWeights", "ModelConfig", "load_model_config"]

BackboneName = Literal["resnet18", "resnet34", "resnet50"]


class ModelConfig(StrictModel):
    """Architecture and input grid of a :class:`~coopmap.model.net.CoopNet`.

    Attributes:
        backbone: torchvision ResNet that extracts features (strides 4, 8, 16, 32).
        geometry: the BEV input grid; rows and cols must be multiples of 32.
        down_ratio: input cells per output cell (the outputs are H/4 x W/4).
        head_channels: channels of the 3x3 conv of every detection head.
        seg_head: ``fcn8`` = the authors' FCN-8s head on layer4/3/2 (15-channel
            branches); ``fpn`` = a small conv head on the keypoint FPN's stride-4
            features (the detection heads' input), which learns the thin classes
            faster on a CPU budget.
        seg_channels: channels of the ``fpn`` head's 3x3 convs.
        seg_dropout: dropout of the segmentation head (FCN branches / before the
            ``fpn`` head's classifier).
        backbone_weights: optional local torchvision state dict of the ResNet
            (ImageNet weights cannot be downloaded here); None = random init.
        canonical_symmetric_yaw: targets of yaw-symmetric classes use yaw modulo pi,
            folded into [-pi/2, pi/2).
        yaw_axis: an extra detection output ``axis`` = (sin 2 yaw, cos 2 yaw), the box's
            axis modulo pi, which has no front / back ambiguity to learn; the
            ``direction`` output then only decides the front: the yaw is the axis turned
            to the side that ``direction`` points to, and the direction confidence is
            the length of ``direction``'s projection onto the axis (trained with an L2
            loss, so that an undecidable view gives a short vector, not a guess).
            False (the paper's network): yaw = atan2 of ``direction``.
    """

    backbone: BackboneName = "resnet50"
    geometry: BEVGeometry = Field(default_factory=BEVGeometry)
    down_ratio: Literal[4] = 4
    head_channels: int = Field(default=64, ge=1)
    seg_head: Literal["fcn8", "fpn"] = "fcn8"
    seg_channels: int = Field(default=64, ge=1)
    seg_dropout: float = Field(default=0.1, ge=0.0, lt=1.0)
    backbone_weights: str | None = None
    canonical_symmetric_yaw: bool = True
    yaw_axis: bool = False

    @model_validator(mode="after")
    def _check_grid(self) -> ModelConfig:
        rows, cols = self.geometry.shape
        if rows % 32 or cols % 32:
            raise ValueError(f"geometry rows/cols must be multiples of 32, got {rows}x{cols}")
        return self

    @property
    def output_geometry(self) -> BEVGeometry:
        """The grid of the network's outputs (input grid / down_ratio)."""
        return self.geometry.downsampled(self.down_ratio)


class LossWeights(StrictModel):
    """Weight of each loss term in the total (all 1 in the paper; ``axis`` only counts
    for a model with ``yaw_axis``)."""

    hm_cen: float = Field(default=1.0, ge=0.0)
    cen_offset: float = Field(default=1.0, ge=0.0)
    direction: float = Field(default=1.0, ge=0.0)
    z_coor: float = Field(default=1.0, ge=0.0)
    dim: float = Field(default=1.0, ge=0.0)
    seg: float = Field(default=1.0, ge=0.0)
    axis: float = Field(default=1.0, ge=0.0)


def load_model_config(preset: str | Path = "paper", **overrides: Any) -> ModelConfig:
    """Load a preset by name (``configs/model/<name>.yaml``) or YAML path, then apply overrides.

    Raises:
        ConfigError: unknown preset, invalid file, or an invalid override (names the field).
    """
    p = Path(preset)
    path = p if p.suffix in (".yaml", ".yml") else preset_path(str(preset), "model")
    cfg = load_config(ModelConfig, path)
    if not overrides:
        return cfg
    data = cfg.model_dump()
    for key, value in overrides.items():
        if isinstance(value, BEVGeometry):
            value = value.model_dump()
        data[key] = value
    return config_from_dict(ModelConfig, data, source=f"{path} + overrides {sorted(overrides)}")
