"""Speed options of the trainer: channels_last on CPU, torch.compile, the validation cache."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import torch
from test_train_loop import TINY_MODEL, FakeSplit

from coopmap.bev.geometry import BEVGeometry
from coopmap.train import AugmentConfig, BEVTrainingSet, TrainConfig, Trainer
from coopmap.train.loop import setup_distributed


def _trainer(tmp_path: Path, **kw: Any) -> Trainer:
    cfg = TrainConfig.model_validate(
        {
            "preset": "fast",
            "epochs": 1,
            "device": "cpu",
            "threads": 1,
            "amp_cpu": False,
            "tensorboard": False,
            "model_overrides": TINY_MODEL,
            "data": {"batch_size": 2, "effective_batch": 2, "workers": 0},
            **kw,
        }
    )
    tr = Trainer(cfg, None, tmp_path, train_source=FakeSplit(4), val_source=FakeSplit(2, seed=9))
    tr.info = setup_distributed("cpu")
    tr._t0 = time.perf_counter()
    tr._setup()
    return tr


def _first_loss(tr: Trainer) -> float:
    """Total loss of the first micro-batch (forward + backward)."""
    tr.train_sampler.set_epoch(0)
    batch = next(iter(tr.train_loader))
    return float(tr._forward_backward(batch, 1, sync=True)["total"].detach())


def test_channels_last_on_cpu_same_arithmetic(tmp_path: Path) -> None:
    # no dropout: its mask is drawn in memory order, which channels_last permutes
    mo = {**TINY_MODEL, "seg_dropout": 0.0}
    plain = _trainer(tmp_path / "a", model_overrides=mo)
    cl = _trainer(tmp_path / "b", channels_last=True, channels_last_cpu=True, model_overrides=mo)
    assert plain.memory_format == torch.contiguous_format
    assert cl.memory_format == torch.channels_last
    conv = cl.model.backbone.stem[0].weight
    assert conv.is_contiguous(memory_format=torch.channels_last) and not conv.is_contiguous()
    # same seed, data and weights: the same losses (fp32; only the summation order differs)
    assert _first_loss(cl) == pytest.approx(_first_loss(plain), rel=1e-4)
    # channels_last alone keeps CPU runs contiguous (the GPU-only default)
    assert _trainer(tmp_path / "c", channels_last=True).memory_format == torch.contiguous_format


def test_compile_wraps_the_network_not_the_saved_model(tmp_path: Path) -> None:
    tr = _trainer(tmp_path, compile=True)
    assert isinstance(tr.net, torch._dynamo.eval_frame.OptimizedModule)
    assert tr.net._orig_mod is tr.model  # checkpoints save the plain model's weights
    assert not isinstance(_trainer(tmp_path / "b").net, torch._dynamo.eval_frame.OptimizedModule)


class _Counting:
    """Wraps the BEV encoder and counts its calls."""

    def __init__(self) -> None:
        from coopmap.bev import encode

        self.encode, self.calls = encode, 0

    def __call__(self, *args: Any, **kwargs: Any) -> np.ndarray:
        self.calls += 1
        return self.encode(*args, **kwargs)


@pytest.mark.parametrize("augmented", [False, True])
def test_cache_keeps_encoded_validation_items(augmented: bool) -> None:
    enc = _Counting()
    split = FakeSplit(3)
    aug = AugmentConfig() if augmented else None
    geo = BEVGeometry(rows=64, cols=64)
    cached = BEVTrainingSet(split, geo, augment=aug, cache=True, encoder=enc)
    fresh = BEVTrainingSet(split, geo, augment=aug, cache=False)
    for epoch in (0, 1, 2):
        for i in range(3):
            a, b = cached[(epoch, i)], fresh[(epoch, i)]
            assert a["name"] == b["name"] == f"{i:06d}"
            torch.testing.assert_close(a["bev"], b["bev"])
            for key in ("hm_cen", "seg", "indices", "obj_mask"):
                np.testing.assert_array_equal(a[key], b[key])
    # unaugmented: encoded once per item; augmented: every epoch (the samples are cached)
    assert enc.calls == (9 if augmented else 3)
