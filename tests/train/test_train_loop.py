"""The training loop: schedule, a tiny run, its files, resume, time budget, DDP (gloo)."""

from __future__ import annotations

import csv
import itertools
import json
import math
import socket
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
import torch

from coopmap.bev.geometry import BEVGeometry
from coopmap.boxes import Boxes
from coopmap.config import config_from_dict
from coopmap.dataset import Sample, write_sample
from coopmap.errors import ConfigError
from coopmap.train import (
    HEAT_IGNORE,
    BEVTrainingSet,
    CosineSchedule,
    EpochSampler,
    TrainConfig,
    load_train_config,
    loop,
    lr_factor,
    train_model,
)

SEG_GEO = BEVGeometry(rows=128, cols=128)
TINY_MODEL = {"geometry": {"rows": 64, "cols": 64}}


class FakeSplit:
    """A few synthetic scans: a floor, boxes with points on them, their footprint masks."""

    def __init__(self, n: int, seed: int = 0) -> None:
        self.geometry = SEG_GEO
        self.samples = [self._make(np.random.default_rng([seed, i]), i) for i in range(n)]

    def __len__(self) -> int:
        return len(self.samples)

    def __getitem__(self, i: int) -> Sample:
        return self.samples[i]

    @staticmethod
    def _make(rng: np.random.Generator, i: int) -> Sample:
        k = 3
        params = np.c_[
            rng.uniform(2, 8, k), rng.uniform(-3, 3, k), np.full(k, 0.0), np.full(k, 0.6),
            np.full(k, 1.0), np.full(k, 1.0), rng.uniform(-math.pi, math.pi, k),
        ]  # fmt: skip
        boxes = Boxes(rng.integers(0, 14, k), params)
        floor = np.c_[rng.uniform(-12, 12, (3000, 2)), np.full(3000, -0.5), np.zeros(3000)]
        local = rng.uniform(-0.5, 0.5, (k, 200, 3)) * [1.0, 0.6, 1.0]
        c, s = np.cos(params[:, 6])[:, None], np.sin(params[:, 6])[:, None]
        obj = np.stack(
            [c * local[..., 0] - s * local[..., 1] + params[:, None, 0],
             s * local[..., 0] + c * local[..., 1] + params[:, None, 1],
             local[..., 2], np.ones((k, 200))], -1,
        ).reshape(-1, 4)  # fmt: skip
        points = np.concatenate([floor, obj]).astype(np.float32)
        xs, ys = SEG_GEO.cell_centres()
        xy = np.stack(np.meshgrid(xs, ys, indexing="ij"), -1).reshape(-1, 2)
        hit = boxes.with_(params=params * [1, 1, 0, 1, 1, 1, 1]).contains_points(
            np.c_[xy, np.zeros(len(xy))]
        )
        seg = np.zeros(len(xy), np.uint8)
        for j in range(k):
            seg[hit[j]] = boxes.cls[j] + 1
        return Sample(f"{i:06d}", points, boxes, seg.reshape(SEG_GEO.shape))


def _cfg(**kw: object) -> TrainConfig:
    base: dict = {
        "preset": "fast",
        "epochs": 2,
        "device": "cpu",
        "threads": 1,
        "log_every": 1,
        "model_overrides": TINY_MODEL,
        "data": {"batch_size": 2, "effective_batch": 4, "workers": 0},
    }
    for key, value in kw.items():
        if isinstance(value, dict) and isinstance(base.get(key), dict):
            base[key] = {**base[key], **value}
        else:
            base[key] = value
    return TrainConfig.model_validate(base)


def _rows(path: Path) -> list[dict[str, str]]:
    with path.open() as f:
        return list(csv.DictReader(f))


def test_lr_factor_reference_values() -> None:
    assert lr_factor(0, 300) == pytest.approx(1.0)
    assert lr_factor(150, 300) == pytest.approx(0.55)
    assert lr_factor(300, 300) == pytest.approx(0.1)
    assert lr_factor(400, 300) == pytest.approx(0.1)  # clipped past the end
    # lr 1e-3 -> 5.5e-4 -> 1e-4 through the LambdaLR the trainer uses (4 steps per epoch)
    opt = torch.optim.Adam([torch.nn.Parameter(torch.zeros(1))], lr=1e-3)
    sched = torch.optim.lr_scheduler.LambdaLR(opt, CosineSchedule(10, 4, 0.1, per_iteration=True))
    lrs = [opt.param_groups[0]["lr"]]
    for _ in range(40):
        opt.step()
        sched.step()
        lrs.append(opt.param_groups[0]["lr"])
    assert lrs[0] == pytest.approx(1e-3)
    assert lrs[20] == pytest.approx(5.5e-4)
    assert lrs[40] == pytest.approx(1e-4)
    assert all(a >= b for a, b in itertools.pairwise(lrs))
    per_epoch = CosineSchedule(10, 4, 0.1, per_iteration=False)
    assert per_epoch(3) == 1.0 and per_epoch(4) == pytest.approx(lr_factor(1, 10))


def test_presets_load() -> None:
    default = load_train_config("default")
    assert default.preset == "paper" and default.data.effective_batch == 64
    assert default.optim.lr == 1e-3 and default.optim.min_lr_factor == 0.1
    assert default.augment.max_rotation == pytest.approx(math.pi / 6)
    small = load_train_config("cpu_small")
    assert (
        small.preset == "fast"
        and small.accumulation_steps() == small.data.effective_batch // small.data.batch_size
    )
    with pytest.raises(
        ConfigError, match=r"effective_batch \(4\) must be >= data.batch_size \(8\)"
    ):
        config_from_dict(TrainConfig, {"data": {"batch_size": 8, "effective_batch": 4}})
    with pytest.raises(ConfigError, match=r"optim\.schedule"):
        config_from_dict(TrainConfig, {"optim": {"schedule": "weekly"}})


def test_dataset_items_and_sampler_are_reproducible() -> None:
    split = FakeSplit(3)
    cfg = _cfg()
    ds = BEVTrainingSet(split, BEVGeometry(rows=64, cols=64), augment=cfg.augment, seed=5)
    a, b = ds[(1, 2)], ds[(1, 2)]
    assert (
        a["bev"].shape == (3, 64, 64)
        and a["hm_cen"].shape == (14, 16, 16)
        and a["seg"].shape == (16, 16)
    )
    assert torch.equal(a["bev"], b["bev"]) and np.array_equal(a["seg"], b["seg"])
    # another epoch draws another augmentation
    assert any(not torch.equal(ds[(e, 2)]["bev"], a["bev"]) for e in range(2, 6))
    # ignored heat never counts as an object centre
    for e in range(6):
        hm = ds[(e, 0)]["hm_cen"]
        assert ((hm == 1.0).sum(axis=(1, 2)) <= 3).all() and hm.max() <= 1.0
    assert any((ds[(e, 0)]["hm_cen"] == np.float32(HEAT_IGNORE)).any() for e in range(6))
    s = EpochSampler(10, shuffle=True, seed=1)
    s.set_epoch(3)
    first = list(s)
    s.skip(4)
    assert list(s) == first[4:] and all(e == 3 for e, _ in first)
    s.set_epoch(4)
    assert len(list(s)) == 10 and sorted(i for _, i in s) == list(range(10))


def test_tiny_run_writes_files_and_resumes(tmp_path: Path) -> None:
    from coopmap.model import load_checkpoint

    train_src, val_src = FakeSplit(6), FakeSplit(2, seed=1)
    out = tmp_path / "run"
    s1 = train_model(_cfg(), None, out, train_source=train_src, val_source=val_src)
    for name in ("log.csv", "best.pt", "last.pt", "config.yaml"):
        assert (out / name).is_file(), name
    assert (
        s1.epochs_done == 2 and s1.iterations == 6 and s1.steps == 4 and s1.accumulation_steps == 2
    )
    rows = _rows(out / "log.csv")
    cols = set(rows[0])
    assert {
        "epoch",
        "iteration",
        "lr",
        "samples_per_s",
        "wall_s",
        "total",
        "hm_cen",
        "seg",
        "dim",
    } <= cols
    assert [r["phase"] for r in rows].count("val") == 2
    assert all(math.isfinite(float(r["total"])) for r in rows)
    # the lr follows the cosine schedule: after step 2 (epoch 1 of 2) factor 0.55
    train_rows = [r for r in rows if r["phase"] == "train"]
    assert float(train_rows[1]["lr"]) == pytest.approx(1e-3 * 0.55, rel=1e-4)
    model, meta = load_checkpoint(out / "best.pt")
    assert model.config.geometry.rows == 64 and meta["preset"] == "fast"
    assert meta["epoch"] in (1, 2) and meta["val_loss"] == pytest.approx(s1.best_val_loss)
    assert "resume" not in meta  # best.pt: weights and run facts only
    cfg_back = load_train_config(out / "config.yaml")
    assert cfg_back == _cfg()

    # resume with a longer schedule: continues at epoch 2, appends to the log
    s2 = train_model(
        _cfg(epochs=3), None, out, resume=True, train_source=train_src, val_source=val_src
    )
    assert s2.epochs_done == 3 and s2.iterations == 9 and s2.steps == 6
    rows2 = _rows(out / "log.csv")
    assert rows2[: len(rows)] == rows
    assert {int(r["epoch"]) for r in rows2[len(rows) :]} == {2}  # 0-based epoch index
    # the schedule follows the new E = 3: after step 5 (epoch 2.5) factor lr_factor(2.5, 3)
    step5 = next(r for r in rows2 if r["phase"] == "train" and r["step"] == "5")
    assert float(step5["lr"]) == pytest.approx(1e-3 * lr_factor(2.5, 3), rel=1e-4)
    _, meta_last = load_checkpoint(out / "last.pt")
    assert meta_last["resume"]["epoch"] == 2 and meta_last["resume"]["step"] == 6


def test_resume_without_checkpoint_fails(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="no checkpoint"):
        train_model(_cfg(), None, tmp_path / "none", resume=True, train_source=FakeSplit(2))


def _write_split(root: Path, split: FakeSplit) -> None:
    for sample in split.samples:
        write_sample(root, sample.name, sample)
    (root / "meta.json").write_text(json.dumps({"geometry": SEG_GEO.model_dump()}))


def test_time_budget_stops_cleanly_and_workers_run(tmp_path: Path) -> None:
    """From a dataset on disk, with a worker process; a tiny budget stops after one step."""
    data = tmp_path / "data"
    _write_split(data / "train", FakeSplit(6))
    _write_split(data / "val", FakeSplit(2, seed=1))
    out = tmp_path / "budget"
    cfg = _cfg(epochs=50, time_budget_min=1e-4, data={"workers": 1})
    s = train_model(cfg, data, out)
    assert s.stopped_by == "time_budget" and s.steps == 1 and s.epochs_done == 0
    assert (out / "best.pt").is_file() and (out / "last.pt").is_file()
    assert [r["phase"] for r in _rows(out / "log.csv")] == ["train", "val"]
    # resuming within the epoch trains only the batches not yet seen
    s2 = train_model(
        cfg.model_copy(update={"time_budget_min": None, "epochs": 1}), data, out, resume=True
    )
    assert s2.epochs_done == 1 and s2.iterations == 3 and s2.steps == 2


def test_schedule_fits_a_budget_shorter_than_one_epoch(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A slow machine (1 s per step on a fake clock), 30 steps an epoch, a 20 s budget: the
    cosine is fitted within the first epoch and reaches its floor when the budget ends."""
    clock = [0.0]
    monkeypatch.setattr(loop, "time", SimpleNamespace(perf_counter=lambda: clock[0]))
    step = loop.Trainer._optimizer_step

    def slow_step(self: loop.Trainer) -> None:
        step(self)
        clock[0] += 1.0

    monkeypatch.setattr(loop.Trainer, "_optimizer_step", slow_step)
    cfg = _cfg(
        epochs=3,
        time_budget_min=20 / 60,
        fit_epochs_to_budget=True,
        data={"batch_size": 1, "effective_batch": 1},
        optim={"lr": 1e-3, "min_lr_factor": 0.1, "schedule": "iteration"},
    )
    train, val = FakeSplit(30), FakeSplit(1, seed=1)
    s = train_model(cfg, None, tmp_path / "fit", train_source=train, val_source=val)
    assert s.stopped_by == "time_budget" and s.epochs_done == 0
    assert 18 <= s.steps <= 22
    lrs = [float(r["lr"]) for r in _rows(tmp_path / "fit" / "log.csv") if r["phase"] == "train"]
    assert lrs[-1] == pytest.approx(1e-4, rel=0.05)  # the floor: 1e-3 x 0.1
    assert lrs[3 * len(lrs) // 4] < 5e-4  # 3/4 of the budget: well down (E = 3: 0.98e-3)
    # without the fit the same run ends near the top of a 3-epoch cosine
    cfg2 = cfg.model_copy(update={"fit_epochs_to_budget": False})
    clock[0] = 0.0
    train_model(cfg2, None, tmp_path / "nofit", train_source=train, val_source=val)
    lrs2 = [float(r["lr"]) for r in _rows(tmp_path / "nofit" / "log.csv") if r["phase"] == "train"]
    assert lrs2[-1] > 8e-4


def test_bf16_autocast_on_cpu(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(loop, "cpu_bf16_native", lambda: True)  # bf16 even where emulated
    s = train_model(
        _cfg(amp_cpu=True, max_iterations=2), None, tmp_path / "amp", train_source=FakeSplit(4)
    )
    assert s.stopped_by == "max_iterations" and s.iterations == 2
    rows = _rows(tmp_path / "amp" / "log.csv")
    assert math.isfinite(float(rows[-1]["total"]))


def test_bf16_falls_back_to_fp32_where_the_cpu_emulates_it(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, caplog: pytest.LogCaptureFixture
) -> None:
    monkeypatch.setattr(loop, "cpu_bf16_native", lambda: False)
    autocasts: list[bool] = []
    real = torch.autocast

    def spy(*args: object, **kw: object) -> object:
        autocasts.append(bool(kw.get("enabled", True)))
        return real(*args, **kw)  # type: ignore[arg-type]

    monkeypatch.setattr(loop.torch, "autocast", spy)
    with caplog.at_level("WARNING", logger="coopmap.train.loop"):
        train_model(
            _cfg(amp_cpu=True, max_iterations=1), None, tmp_path / "fp32", train_source=FakeSplit(2)
        )
    assert "neither AMX nor AVX512-BF16" in caplog.text and "training in fp32" in caplog.text
    assert autocasts and not any(autocasts)


def _free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def test_ddp_world_size_one_gloo(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import torch.distributed as dist

    for k, v in {"RANK": "0", "LOCAL_RANK": "0", "WORLD_SIZE": "1", "MASTER_ADDR": "127.0.0.1",
                 "MASTER_PORT": str(_free_port())}.items():  # fmt: skip
        monkeypatch.setenv(k, v)
    s = train_model(
        _cfg(epochs=1), None, tmp_path / "ddp", train_source=FakeSplit(4), val_source=FakeSplit(2)
    )
    assert s.epochs_done == 1 and s.iterations == 2 and s.steps == 1
    assert not dist.is_initialized()  # the group is torn down again
    assert (tmp_path / "ddp" / "best.pt").is_file()


def test_init_weights_of_another_shape_name_the_first_tensor(tmp_path: Path) -> None:
    from coopmap.errors import ConfigError
    from coopmap.model import build_model, save_checkpoint

    other = tmp_path / "w.pt"
    save_checkpoint(other, build_model("fast", head_channels=16, **TINY_MODEL))
    cfg = _cfg().model_copy(update={"init_weights": str(other)})
    with pytest.raises(ConfigError, match=r"do not fit preset 'fast': \d+ of another shape"):
        train_model(cfg, None, tmp_path / "run", train_source=FakeSplit(2), val_source=FakeSplit(2))


def test_lr_factors_give_a_prefix_its_own_adam_group_on_the_same_schedule(
    tmp_path: Path,
) -> None:
    from coopmap.model import build_model
    from coopmap.train.loop import param_groups

    model = build_model("fast", geometry=BEVGeometry(rows=64, cols=64), yaw_axis=True)
    groups = param_groups(model, 1e-4, {"det_head.heads.axis.": 10.0})
    n_axis = sum(1 for n, _ in model.named_parameters() if n.startswith("det_head.heads.axis."))
    assert [g["lr"] for g in groups] == [1e-4, pytest.approx(1e-3)]
    assert len(groups[1]["params"]) == n_axis == 12
    assert len(groups[0]["params"]) + n_axis == len(list(model.parameters()))
    with pytest.raises(
        ConfigError, match=r"no parameter of the model starts with \['det_head.x'\]"
    ):
        param_groups(model, 1e-4, {"det_head.x": 2.0})
    with pytest.raises(ValueError, match="factors > 0"):
        _cfg(optim={"lr_factors": {"backbone.": 0.0}})
    # in a run, the group keeps its factor along the cosine schedule and through --resume
    from coopmap.train.state import read_resume_state

    cfg = _cfg(
        epochs=1,
        model_overrides={**TINY_MODEL, "yaw_axis": True},
        optim={"lr_factors": {"det_head.heads.axis.": 10.0}},
    )
    src, val = FakeSplit(4), FakeSplit(2, seed=1)
    train_model(cfg, None, tmp_path / "r", train_source=src, val_source=val)
    again = _cfg(
        epochs=2,
        model_overrides={**TINY_MODEL, "yaw_axis": True},
        optim={"lr_factors": {"det_head.heads.axis.": 10.0}},
    )
    train_model(again, None, tmp_path / "r", resume=True, train_source=src, val_source=val)
    groups_back = read_resume_state(tmp_path / "r" / "last.pt").optimizer["param_groups"]
    lrs = [g["lr"] for g in groups_back]
    assert len(lrs) == 2 and lrs[0] == pytest.approx(1e-4) and lrs[1] == pytest.approx(1e-3)
