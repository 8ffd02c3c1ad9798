"""The paper's learning-rate schedule: cosine decay from the initial rate to a floor.

``factor(e) = ((1 + cos(pi e / E)) / 2) * (1 - f) + f`` with ``f = 0.1`` in the paper;
:class:`CosineSchedule` evaluates it per optimizer step for ``torch``'s ``LambdaLR``.
"""

from __future__ import annotations

import math

__all__ = ["CosineSchedule", "lr_factor"]


def lr_factor(epoch: float, total_epochs: float, min_factor: float = 0.1) -> float:
    """The paper's cosine decay: ``((1 + cos(pi e / E)) / 2) * (1 - f) + f`` (e clipped to E)."""
    e = min(max(epoch, 0.0), total_epochs)
    return ((1.0 + math.cos(math.pi * e / total_epochs)) / 2.0) * (1.0 - min_factor) + min_factor


class CosineSchedule:
    """``LambdaLR`` callable over optimizer steps; its attributes go into the checkpoint.

    ``per_iteration``: the factor at the fractional epoch ``step / steps_per_epoch``;
    otherwise at the integer epoch ``step // steps_per_epoch``.
    """

    def __init__(
        self, total_epochs: float, steps_per_epoch: int, min_factor: float, per_iteration: bool
    ) -> None:
        self.total_epochs = float(total_epochs)
        self.steps_per_epoch = int(steps_per_epoch)
        self.min_factor = float(min_factor)
        self.per_iteration = bool(per_iteration)

    def epoch_of(self, step: int) -> float:
        """The (fractional or integer) epoch at optimizer step ``step``."""
        e = step / self.steps_per_epoch
        return e if self.per_iteration else math.floor(e)

    def __call__(self, step: int) -> float:
        return lr_factor(self.epoch_of(step), self.total_epochs, self.min_factor)
