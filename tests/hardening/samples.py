"""Tiny on-disk dataset splits for the hardening tests (written with coopmap.dataset)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from coopmap.bev.geometry import BEVGeometry
from coopmap.boxes import Boxes
from coopmap.dataset import Sample, write_sample

GEO = BEVGeometry()


def write_split(root: Path, n: int = 4, seed: int = 0) -> Path:
    """``n`` samples of a floor and one 1 x 1 x 1 m box each, coopmap layout, meta.json."""
    rng = np.random.default_rng(seed)
    for i in range(n):
        x, y = rng.uniform(2, 8), rng.uniform(-3, 3)
        boxes = Boxes.from_rows([[0, x, y, 0.0, 1.0, 1.0, 1.0, 0.0]])
        floor = np.c_[rng.uniform(0, 10, (2000, 2)) - [0, 5], np.full(2000, -0.5), np.zeros(2000)]
        block = np.c_[rng.uniform(-0.5, 0.5, (300, 3)) + np.array([x, y, 0.0]), np.ones(300)]
        points = np.concatenate([floor, block]).astype(np.float32)
        write_sample(root, f"{i:06d}", Sample(f"{i:06d}", points, boxes))
    (root / "meta.json").write_text(json.dumps({"geometry": GEO.model_dump()}))
    return root
