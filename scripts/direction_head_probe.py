"""Is a box's front in the shipped network's features? A probe with frozen features.

    python scripts/direction_head_probe.py cache --data data/rand13/train --num 4000 --out probe/train.npz
    python scripts/direction_head_probe.py cache --data data/fresh/test --out probe/test.npz
    python scripts/direction_head_probe.py train --train probe/train.npz --test probe/test.npz --arch deep

``cache`` runs the shipped model (or ``--weights``) over a labelled split and keeps, for
every labelled object, the neck's three levels resized to the output grid and cut to a
7 x 7 window around the object's centre cell (float16, (448, 7, 7) for the fast preset),
with the class, the true yaw and the network's own ``direction`` / ``axis`` outputs at
that cell. ``train`` prints, per class that is not yaw-symmetric, how often the front is
right (|yaw error| < pi/2, the rule of ``coopmap evaluate``'s ``direction_right``) for the
shipped decode (``base``, with the mean direction confidence of its right and wrong
fronts) and for a new direction head trained on the cached windows (``small``: the
shipped head's shape, 3x3 conv to 32, ReLU, 1x1; ``deep``: three 3x3 convs of 64), its
front read along the network's own axis as the decode does. A head that does much better
than ``base`` says the front is in the features and the head or its loss is the limit; one
that does not says the features do not hold it.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F
from rich.console import Console
from rich.table import Table
from torch import nn

from coopmap.classes import CLASS_NAMES, yaw_symmetric_mask
from coopmap.dataset import DatasetSplit
from coopmap.model.checkpoint import default_weights_path, load_checkpoint
from coopmap.train.data import BEVTrainingSet

WINDOW = 3
"""Half size of the cached window, output cells (7 x 7)."""

# meta columns: sample, class, true yaw, direction (sin, cos), axis (sin 2y, cos 2y), row, col
_CLS, _YAW, _DIR, _AXIS = 1, 2, slice(3, 5), slice(5, 7)


def cache(data: Path, start: int, num: int | None, out: Path, weights: Path | None) -> None:
    """Write ``out`` (npz): ``feats`` (K, C, 7, 7) float16 and ``meta`` (K, 9) float64."""
    torch.set_num_threads(1)
    model, _ = load_checkpoint(weights or default_weights_path())
    split = DatasetSplit(data)
    stop = len(split) if num is None else min(start + num, len(split))
    items = BEVTrainingSet(split, model.config.geometry, augment=None, indices=range(start, stop))
    feats, meta, t0 = [], [], time.time()
    with torch.no_grad():
        for i in range(len(items)):
            it = items[i]
            bev = it["bev"][None]
            size = (bev.shape[-2] // 4, bev.shape[-1] // 4)
            levels = model.neck(model.backbone(bev))
            outs = model.det_head(levels, size)
            grid = [
                lvl if lvl.shape[-2:] == size else F.interpolate(lvl, size=size, mode="bilinear")
                for lvl in levels
            ]
            cat = F.pad(torch.cat(grid, 1)[0], (WINDOW,) * 4)
            used = it["obj_mask"] > 0
            for idx, cls, d in zip(
                it["indices"][used], it["cls"][used], it["direction"][used], strict=True
            ):
                r, c = divmod(int(idx), size[1])
                feats.append(cat[:, r : r + 2 * WINDOW + 1, c : c + 2 * WINDOW + 1].half().numpy())
                pd = outs["direction"][0, :, r, c].numpy()
                pa = outs["axis"][0, :, r, c].numpy()
                yaw = float(np.arctan2(d[0], d[1]))
                meta.append([start + i, int(cls), yaw, pd[0], pd[1], pa[0], pa[1], r, c])
            if i % 200 == 0:
                print(f"{i}/{len(items)} scans, {len(meta)} objects, {time.time() - t0:.0f} s")
    out.parent.mkdir(parents=True, exist_ok=True)
    np.savez(out, feats=np.stack(feats), meta=np.array(meta, dtype=np.float64))
    print(f"wrote {out}: {len(meta)} objects from {len(items)} scans, {time.time() - t0:.0f} s")


def _load(paths: list[Path]) -> tuple[np.ndarray, np.ndarray]:
    fs, ms = [], []
    for p in paths:
        z = np.load(p)
        fs.append(z["feats"])
        ms.append(z["meta"])
    f, m = np.concatenate(fs), np.concatenate(ms)
    keep = ~yaw_symmetric_mask()[m[:, _CLS].astype(int)]
    return f[keep], m[keep]


def _front(v: np.ndarray, meta: np.ndarray) -> np.ndarray:
    """(K,) yaw: the network's axis, turned by pi where the direction ``v`` (K, 2) says so."""
    pa = meta[:, _AXIS]
    axis = np.arctan2(pa[:, 0], pa[:, 1]) / 2
    proj = v[:, 0] * np.sin(axis) + v[:, 1] * np.cos(axis)
    return np.where(proj >= 0, axis, axis + np.pi)


def _right(yaw: np.ndarray, meta: np.ndarray) -> np.ndarray:
    return np.abs(np.angle(np.exp(1j * (yaw - meta[:, _YAW])))) < np.pi / 2


def _mean(x: np.ndarray) -> str:
    return f"{x.mean():.2f}" if len(x) else "-"


def _head(arch: str, channels: int) -> tuple[nn.Module, int]:
    """The head and how many cells it trims off each side of the window."""
    if arch == "small":
        return nn.Sequential(nn.Conv2d(channels, 32, 3), nn.ReLU(), nn.Conv2d(32, 2, 1)), 2
    layers: list[nn.Module] = []
    c = channels
    for _ in range(3):
        layers += [nn.Conv2d(c, 64, 3), nn.BatchNorm2d(64), nn.ReLU()]
        c = 64
    return nn.Sequential(*layers, nn.Conv2d(64, 2, 1)), 0


def train(train_paths: list[Path], test_paths: list[Path], arch: str, epochs: int) -> None:
    """Train a direction head on the cached windows; print the per-class table."""
    torch.manual_seed(0)
    f_tr, m_tr = _load(train_paths)
    f_te, m_te = _load(test_paths)
    net, trim = _head(arch, f_tr.shape[1])

    def batch(f: np.ndarray, idx: np.ndarray) -> torch.Tensor:
        x = torch.from_numpy(f[idx].astype(np.float32))
        return x[:, :, trim : x.shape[2] - trim, trim : x.shape[3] - trim] if trim else x

    def predict(f: np.ndarray) -> np.ndarray:
        net.eval()
        with torch.no_grad():
            out = [
                net(batch(f, np.arange(i, min(i + 512, len(f))))).flatten(1).numpy()
                for i in range(0, len(f), 512)
            ]
        net.train()
        return np.concatenate(out)

    bs = 128
    steps = max(1, epochs * (len(f_tr) // bs))
    opt = torch.optim.AdamW(net.parameters(), 1e-3, weight_decay=1e-2)
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, 2e-3, total_steps=steps)
    target = torch.from_numpy(np.stack([np.sin(m_tr[:, _YAW]), np.cos(m_tr[:, _YAW])], 1)).float()
    rng, t0 = np.random.default_rng(0), time.time()
    for _ in range(epochs):
        perm = rng.permutation(len(f_tr))
        for k in range(len(f_tr) // bs):
            idx = np.sort(perm[k * bs : (k + 1) * bs])
            loss = ((net(batch(f_tr, idx)).flatten(1) - target[idx]) ** 2).sum(1).mean()
            opt.zero_grad()
            loss.backward()
            opt.step()
            sched.step()
    base = _right(_front(m_te[:, _DIR], m_te), m_te)
    new = _right(_front(predict(f_te), m_te), m_te)
    pd = m_te[:, _DIR]
    pa = m_te[:, _AXIS]
    axis = np.arctan2(pa[:, 0], pa[:, 1]) / 2
    conf = np.minimum(np.abs(pd[:, 0] * np.sin(axis) + pd[:, 1] * np.cos(axis)), 1.0)
    table = Table(
        title=f"front right, {len(f_te)} test objects ({len(f_tr)} trained on, "
        f"{arch} head, {epochs} epochs, {time.time() - t0:.0f} s)"
    )
    for col in ("class", "objects", "base", "base conf right / wrong", f"{arch} head"):
        table.add_column(col, justify="right")
    cls = m_te[:, _CLS].astype(int)
    for c in [*np.unique(cls).tolist(), None]:
        sel = np.ones(len(cls), bool) if c is None else cls == c
        table.add_row(
            "all" if c is None else CLASS_NAMES[c],
            str(int(sel.sum())),
            f"{base[sel].mean():.3f}",
            f"{_mean(conf[sel & base])} / {_mean(conf[sel & ~base])}",
            f"{new[sel].mean():.3f}",
        )
    Console().print(table)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    c = sub.add_parser("cache", help="cache the features at the labelled centres of a split")
    c.add_argument("--data", type=Path, required=True, help="a split folder (lidar/, label/, ...)")
    c.add_argument("--start", type=int, default=0)
    c.add_argument("--num", type=int, default=None, help="scans (default all)")
    c.add_argument("--out", type=Path, required=True)
    c.add_argument("--weights", type=Path, default=None, help="default: the shipped model")
    t = sub.add_parser("train", help="train a direction head on cached features; compare")
    t.add_argument("--train", type=Path, nargs="+", required=True)
    t.add_argument("--test", type=Path, nargs="+", required=True)
    t.add_argument("--arch", choices=("small", "deep"), default="deep")
    t.add_argument("--epochs", type=int, default=8)
    a = ap.parse_args()
    if a.cmd == "cache":
        cache(a.data, a.start, a.num, a.out, a.weights)
    else:
        train(a.train, a.test, a.arch, a.epochs)


if __name__ == "__main__":
    main()
