"""ResNet feature extractor: the four residual stages of a torchvision ResNet."""

from __future__ import annotations

from pathlib import Path

import torch
import torchvision
from torch import nn

from coopmap.errors import ModelError

__all__ = ["ResNetBackbone"]

_BUILDERS = {
    "resnet18": torchvision.models.resnet18,
    "resnet34": torchvision.models.resnet34,
    "resnet50": torchvision.models.resnet50,
}


class ResNetBackbone(nn.Module):
    """torchvision ResNet without its pooling and classifier.

    ``forward(x)`` maps a (B, 3, H, W) BEV to the outputs of layer1..layer4 at strides
    4, 8, 16, 32, with :attr:`channels` channels (64/128/256/512 for ResNet-18/34,
    256/512/1024/2048 for ResNet-50).
    """

    def __init__(self, name: str = "resnet50", weights: str | Path | None = None) -> None:
        super().__init__()
        if name not in _BUILDERS:
            raise ModelError(f"unknown backbone {name!r}; expected one of {sorted(_BUILDERS)}")
        net = _BUILDERS[name](weights=None)
        if weights is not None:
            _load_resnet_weights(net, Path(weights))
        self.stem = nn.Sequential(net.conv1, net.bn1, net.relu, net.maxpool)
        self.layer1, self.layer2, self.layer3, self.layer4 = (
            net.layer1,
            net.layer2,
            net.layer3,
            net.layer4,
        )
        expansion = 4 if name == "resnet50" else 1
        self.channels: tuple[int, int, int, int] = tuple(c * expansion for c in (64, 128, 256, 512))  # type: ignore[assignment]

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, ...]:
        """(B, 3, H, W) -> (c1 [B,C1,H/4,W/4], c2 [../8], c3 [../16], c4 [../32])."""
        c1 = self.layer1(self.stem(x))
        c2 = self.layer2(c1)
        c3 = self.layer3(c2)
        c4 = self.layer4(c3)
        return c1, c2, c3, c4


def _load_resnet_weights(net: nn.Module, path: Path) -> None:
    """Load a local torchvision ResNet state dict (the classifier ``fc.*`` may be absent)."""
    if not path.is_file():
        raise ModelError(f"backbone weights file {path} does not exist")
    state = torch.load(path, map_location="cpu", weights_only=True)
    if isinstance(state, dict) and "state_dict" in state:
        state = state["state_dict"]
    state = {k: v for k, v in state.items() if not k.startswith("fc.")}
    missing, unexpected = net.load_state_dict(state, strict=False)
    missing = [k for k in missing if not k.startswith("fc.")]
    if missing or unexpected:
        raise ModelError(
            f"backbone weights {path} do not fit: missing {missing[:5]}, unexpected {unexpected[:5]}"
        )
