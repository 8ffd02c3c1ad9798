"""scripts/direction_head_probe.py: the decode's front rule, and cache -> train end to end."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from script_loader import load_script

from coopmap.classes import yaw_symmetric_mask
from coopmap.sim.generate import generate_dataset, load_generator_config


@pytest.fixture(scope="module")
def probe():  # type: ignore[no-untyped-def]
    return load_script("direction_head_probe")


def _meta(yaw: float, direction: float, axis: float) -> np.ndarray:
    """One meta row: true ``yaw``, the network's direction at angle ``direction`` and its
    axis output at ``axis`` (modulo pi)."""
    return np.array(
        [
            [
                0,
                0,
                yaw,
                math.sin(direction),
                math.cos(direction),
                math.sin(2 * axis),
                math.cos(2 * axis),
                0,
                0,
            ]
        ]
    )


@pytest.mark.parametrize(
    ("yaw", "direction", "axis", "right"),
    [
        (0.3, 0.3, 0.3, True),
        (0.3, 0.3 + math.pi, 0.3, False),  # the direction points backwards along the axis
        (0.3 + math.pi, 0.3 + math.pi, 0.3, True),  # the axis is modulo pi: the front is not
        (2.0, 1.2, 2.0 - math.pi, True),  # a direction 0.8 rad off still picks the right end
    ],
)
def test_front_is_read_along_the_axis_as_the_decode_does(
    probe, yaw, direction, axis, right
) -> None:  # type: ignore[no-untyped-def]
    meta = _meta(yaw, direction, axis)
    front = probe._front(meta[:, 3:5], meta)
    assert abs(math.remainder(front[0] - axis, math.pi)) < 1e-9  # on the axis
    assert bool(probe._right(front, meta)[0]) is right


def test_cache_then_train_on_simulated_scans(probe, tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    generate_dataset(tmp_path / "data", {"test": 3}, 5, load_generator_config())
    out = tmp_path / "probe.npz"
    probe.cache(tmp_path / "data" / "test", 0, None, out, None)
    z = np.load(out)
    feats, meta = z["feats"], z["meta"]
    k = len(meta)
    assert k > 0 and feats.shape == (k, 448, 7, 7) and feats.dtype == np.float16
    assert set(meta[:, 0].astype(int)) <= {0, 1, 2}  # sample index
    assert np.all((meta[:, 7:9] >= 0) & (meta[:, 7:9] < 80))  # centre cell on the 80 x 80 grid
    assert np.all(np.abs(meta[:, 2]) <= math.pi + 1e-6)
    if not np.any(~yaw_symmetric_mask()[meta[:, 1].astype(int)]):
        pytest.skip("only yaw-symmetric objects in these scans")
    probe.train([out], [out], "small", 1)
    text = capsys.readouterr().out
    assert "front right" in text and "all" in text and "small head" in text
