"""The two task heads: keypoint detection (CenterNet-style) and FCN segmentation."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import torch
import torch.nn.functional as F
from torch import nn

from coopmap.classes import NUM_CLASSES, NUM_SEG_CLASSES

__all__ = [
    "AXIS_OUTPUT",
    "DETECTION_OUTPUTS",
    "DetectionHead",
    "FPNSegmentationHead",
    "SegmentationHead",
    "softmax_fuse",
]

DETECTION_OUTPUTS: dict[str, int] = {
    "hm_cen": NUM_CLASSES,  # class-centre heatmap logits (sigmoid -> score)
    "cen_offset": 2,  # sub-cell offset of the centre (row, col), output cells
    "direction": 2,  # (sin, cos) of yaw
    "z_coor": 1,  # box-centre height, m, sensor frame
    "dim": 3,  # log of (w, l, h) in metres
}
"""Name -> channel count of every detection output, in the order the model returns them."""

AXIS_OUTPUT: dict[str, int] = {"axis": 2}  # (sin 2 yaw, cos 2 yaw): ModelConfig.yaw_axis

HEATMAP_BIAS = -2.19  # sigmoid(-2.19) = 0.1: the prior of CenterNet's heatmap


def _head(in_channels: int, mid: int, out: int, name: str) -> nn.Sequential:
    """3x3 conv to ``mid`` -> ReLU -> 1x1 conv to ``out``, initialised as the authors'."""
    final = nn.Conv2d(mid, out, kernel_size=1)
    block = nn.Sequential(
        nn.Conv2d(in_channels, mid, kernel_size=3, padding=1), nn.ReLU(inplace=True), final
    )
    assert final.bias is not None
    if name == "hm_cen":
        nn.init.constant_(final.bias, HEATMAP_BIAS)
    else:
        nn.init.normal_(final.weight, std=0.001)
        nn.init.constant_(final.bias, 0.0)
    return block


class DetectionHead(nn.Module):
    """One small head per output and pyramid level, fused by a per-pixel softmax over levels.

    Every level's output is resized to the output grid (H/4, W/4); for each output
    channel and pixel the levels' values ``o_i`` are combined as
    ``sum_i softmax_i(o) * o_i`` (SFA3D's keypoint FPN).
    """

    def __init__(
        self,
        level_channels: Sequence[int],
        head_channels: int = 64,
        outputs: Mapping[str, int] | None = None,
    ) -> None:
        super().__init__()
        self.outputs = dict(DETECTION_OUTPUTS if outputs is None else outputs)
        self.heads = nn.ModuleDict(
            {
                name: nn.ModuleList(_head(c, head_channels, n, name) for c in level_channels)
                for name, n in self.outputs.items()
            }
        )

    def forward(
        self, levels: Sequence[torch.Tensor], size: tuple[int, int]
    ) -> dict[str, torch.Tensor]:
        """Levels [(B, C_i, h_i, w_i)] -> {name: (B, n, size[0], size[1])}."""
        out: dict[str, torch.Tensor] = {}
        for name, per_level in self.heads.items():
            maps = [_resize(head(x), size) for head, x in zip(per_level, levels, strict=True)]  # type: ignore[call-overload]
            out[name] = softmax_fuse(maps)
        return out


def softmax_fuse(maps: Sequence[torch.Tensor]) -> torch.Tensor:
    """``sum_i softmax_i(o) * o_i`` over same-shape maps ``o_i``, element-wise.

    Written out (max-subtracted exponentials) rather than as a softmax over a stacked
    last axis, which is several times slower on a CPU.
    """
    top = maps[0]
    for m in maps[1:]:
        top = torch.maximum(top, m)
    weights = [torch.exp(m - top) for m in maps]
    num, den = weights[0] * maps[0], weights[0]
    for w, m in zip(weights[1:], maps[1:], strict=True):
        num, den = num + w * m, den + w
    return num / den


def _resize(x: torch.Tensor, size: tuple[int, int]) -> torch.Tensor:
    if tuple(x.shape[-2:]) == tuple(size):
        return x
    return F.interpolate(x, size=size, mode="bilinear", align_corners=False)


def _fcn_branch(in_channels: int, out: int, dropout: float) -> nn.Sequential:
    """torchvision's FCNHead: 3x3 conv to C/4 (no bias), BN, ReLU, dropout, 1x1 conv."""
    mid = in_channels // 4
    return nn.Sequential(
        nn.Conv2d(in_channels, mid, kernel_size=3, padding=1, bias=False),
        nn.BatchNorm2d(mid),
        nn.ReLU(inplace=True),
        nn.Dropout(dropout),
        nn.Conv2d(mid, out, kernel_size=1),
    )


def _deconv2(channels: int) -> nn.ConvTranspose2d:
    """Stride-2 3x3 transposed conv that exactly doubles the size (output_padding 1)."""
    return nn.ConvTranspose2d(channels, channels, 3, stride=2, padding=1, output_padding=1)


class SegmentationHead(nn.Module):
    """FCN-8s-style segmentation from layer4, layer3 and layer2 (the authors' head).

    Each stage gets an FCN branch to 15 class scores (ReLU'd as the authors do); the
    coarsest scores are deconvolved (x2) and added to the next, batch-normalised, and
    so on (608 input: 19 -> 38 -> 76), then a last deconvolution and a bilinear resize
    give (B, 15, H/4, W/4) logits.
    """

    def __init__(
        self,
        in_channels: tuple[int, int, int],
        num_classes: int = NUM_SEG_CLASSES,
        dropout: float = 0.1,
    ) -> None:
        super().__init__()
        c2, c3, c4 = in_channels
        self.branch4 = _fcn_branch(c4, num_classes, dropout)
        self.branch3 = _fcn_branch(c3, num_classes, dropout)
        self.branch2 = _fcn_branch(c2, num_classes, dropout)
        self.up4 = _deconv2(num_classes)
        self.bn3 = nn.BatchNorm2d(num_classes)
        self.up3 = _deconv2(num_classes)
        self.bn2 = nn.BatchNorm2d(num_classes)
        self.up2 = _deconv2(num_classes)
        nn.init.normal_(self.up2.weight, std=0.001)  # final layer: start from uniform logits
        nn.init.zeros_(self.up2.bias)  # type: ignore[arg-type]

    def forward(
        self, c2: torch.Tensor, c3: torch.Tensor, c4: torch.Tensor, size: tuple[int, int]
    ) -> torch.Tensor:
        """layer2 (B,C2,H/8,W/8), layer3 (../16), layer4 (../32) -> (B, 15, *size) logits."""
        s4 = torch.relu(self.branch4(c4))
        s3 = torch.relu(self.branch3(c3))
        s2 = torch.relu(self.branch2(c2))
        s3 = self.bn3(self.up4(s4) + s3)  # [B, 15, H/16, W/16]
        s2 = self.bn2(self.up3(s3) + s2)  # [B, 15, H/8, W/8]
        return _resize(self.up2(s2), size)  # [B, 15, H/4, W/4]


class FPNSegmentationHead(nn.Module):
    """Segmentation from the keypoint FPN's stride-4 features (the detection heads' input).

    ``cat(f2, f3)`` (B, C2 + C1, H/4, W/4) -> 1x1 conv (reduce) -> 3x3 conv -> 3x3 conv
    (dilation 2), each with BN + ReLU -> dropout -> 1x1 conv -> (B, 15, H/4, W/4) logits.
    It shares the features the detection heads train, so the segmentation gradient
    refines the same pyramid.
    """

    def __init__(
        self,
        in_channels: tuple[int, int],
        channels: int = 64,
        num_classes: int = NUM_SEG_CLASSES,
        dropout: float = 0.1,
    ) -> None:
        super().__init__()

        def block(cin: int, kernel: int, dilation: int = 1) -> list[nn.Module]:
            pad = dilation * (kernel // 2)
            conv = nn.Conv2d(cin, channels, kernel, padding=pad, dilation=dilation, bias=False)
            return [conv, nn.BatchNorm2d(channels), nn.ReLU(inplace=True)]

        self.body = nn.Sequential(
            *block(sum(in_channels), 1),
            *block(channels, 3),
            *block(channels, 3, dilation=2),
            nn.Dropout(dropout),
            nn.Conv2d(channels, num_classes, kernel_size=1),
        )

    def forward(self, f2: torch.Tensor, f3: torch.Tensor, size: tuple[int, int]) -> torch.Tensor:
        """f2 (B,C2,H/4,W/4), f3 (B,C1,H/4,W/4) -> (B, 15, *size) logits."""
        return _resize(self.body(torch.cat([f2, f3], dim=1)), size)
