"""Keypoint feature pyramid (SFA3D's fpn_resnet): three fused levels for the heads."""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

__all__ = ["KeypointFPN"]


def _up2(x: torch.Tensor) -> torch.Tensor:
    return F.interpolate(x, scale_factor=2.0, mode="bilinear", align_corners=True)


class KeypointFPN(nn.Module):
    """Top-down fusion of the ResNet stages by upsampling, concatenation and 1x1 convs.

    With backbone channels (C1, C2, C3, C4) (ResNet-50: 256, 512, 1024, 2048)::

        f1 = up2(conv1x1(cat(up2(c4), c3)))   C4+C3 -> C3, stride 8   (3072 -> 1024)
        f2 = up2(conv1x1(cat(f1, c2)))        C3+C2 -> C2, stride 4   (1536 -> 512)
        f3 = conv1x1(cat(f2, c1))             C2+C1 -> C1, stride 4   (768 -> 256)

    :attr:`channels` = (C3, C2, C1), the channels of (f1, f2, f3).
    """

    def __init__(self, in_channels: tuple[int, int, int, int]) -> None:
        super().__init__()
        c1, c2, c3, c4 = in_channels
        self.fuse1 = nn.Conv2d(c4 + c3, c3, kernel_size=1)
        self.fuse2 = nn.Conv2d(c3 + c2, c2, kernel_size=1)
        self.fuse3 = nn.Conv2d(c2 + c1, c1, kernel_size=1)
        self.channels: tuple[int, int, int] = (c3, c2, c1)

    def forward(self, feats: tuple[torch.Tensor, ...]) -> list[torch.Tensor]:
        """(c1, c2, c3, c4) -> [f1 (B,C3,H/8,W/8), f2 (B,C2,H/4,W/4), f3 (B,C1,H/4,W/4)]."""
        c1, c2, c3, c4 = feats
        f1 = _up2(self.fuse1(torch.cat([_up2(c4), c3], dim=1)))
        f2 = _up2(self.fuse2(torch.cat([f1, c2], dim=1)))
        f3 = self.fuse3(torch.cat([f2, c1], dim=1))
        return [f1, f2, f3]
