"""The checkpoint state of a run (train/state.py) and the loop's logs (train/logs.py)."""

from __future__ import annotations

import random
from pathlib import Path

import numpy as np
import pytest
import torch

from coopmap.errors import ConfigError
from coopmap.model import build_model, save_checkpoint
from coopmap.train.distributed import DistInfo, any_rank, sum_over_ranks
from coopmap.train.logs import CsvLog, Meter, last_train_total
from coopmap.train.schedule import CosineSchedule
from coopmap.train.state import (
    Progress,
    read_resume_state,
    rng_state,
    run_meta,
    seed_everything,
    set_rng_state,
    write_checkpoint,
)

# The format ``--resume`` reads (runs in progress were written with it): keep these keys.
META_KEYS = {"preset", "train_config", "epoch", "val_loss", "step"}
RESUME_KEYS = {
    "epoch", "batches_done", "iteration", "step", "best_loss", "best_epoch", "last_val",
    "optimizer", "scheduler", "rng",
}  # fmt: skip


def _draws() -> tuple[float, float, float]:
    return random.random(), float(np.random.rand()), float(torch.rand(1))  # noqa: NPY002


def test_rng_state_round_trip_restores_every_generator() -> None:
    seed_everything(7)
    state = rng_state()
    first = _draws()
    set_rng_state(state)
    assert _draws() == first


def _optimizer_and_schedule(model: torch.nn.Module) -> tuple[torch.optim.Adam, object]:
    opt = torch.optim.Adam(model.parameters(), lr=1e-3)
    sched = torch.optim.lr_scheduler.LambdaLR(opt, CosineSchedule(4, 2, 0.1, per_iteration=True))
    return opt, sched


def test_last_checkpoint_format_and_round_trip(tmp_path: Path) -> None:
    model = build_model("fast", geometry={"rows": 64, "cols": 64})
    opt, sched = _optimizer_and_schedule(model)
    sum(v.sum() for v in model(torch.zeros(1, 3, 64, 64)).values()).backward()
    opt.step()
    sched.step()  # type: ignore[attr-defined]
    progress = Progress(epoch=1, batches_done=3, iteration=7, step=2, best_loss=1.5, best_epoch=1)
    meta = run_meta("fast", {"epochs": 4}, 1, progress, resume=(opt, sched))
    assert set(meta) == META_KEYS | {"resume"} and set(meta["resume"]) == RESUME_KEYS
    assert set(run_meta("fast", {}, 1, progress)) == META_KEYS  # best.pt: no resume state

    path = tmp_path / "last.pt"
    write_checkpoint(path, model, meta)
    assert not path.with_suffix(".tmp").exists()
    state = read_resume_state(path)
    assert state.progress == progress
    assert (
        state.scheduler["last_epoch"] == 1 and state.scheduler["lr_lambdas"][0]["total_epochs"] == 4
    )
    fresh = build_model("fast", geometry={"rows": 64, "cols": 64})
    fresh.load_state_dict(state.state_dict)
    opt2, _ = _optimizer_and_schedule(fresh)
    opt2.load_state_dict(state.optimizer)
    for a, b in zip(model.state_dict().values(), fresh.state_dict().values(), strict=True):
        assert torch.equal(a, b)


def test_a_weights_only_checkpoint_is_not_resumable(tmp_path: Path) -> None:
    path = tmp_path / "best.pt"
    save_checkpoint(path, build_model("fast", geometry={"rows": 64, "cols": 64}), epoch=1)
    with pytest.raises(ConfigError, match=r"best\.pt is not a coopmap training checkpoint"):
        read_resume_state(path)


def test_single_process_collectives_are_identities() -> None:
    info = DistInfo()
    assert not info.distributed and info.is_main
    t = torch.tensor([1.0, 2.0])
    assert sum_over_ranks(t, info) is t and sum_over_ranks(t, None) is t
    assert any_rank(True, info) and not any_rank(False, info)


def test_meter_weights_by_samples_and_csv_log_keeps_its_columns(tmp_path: Path) -> None:
    meter = Meter()
    meter.add({"total": 1.0, "heat": 0.5}, 1)
    meter.add({"total": 4.0, "heat": 2.0}, 3)
    assert meter.mean() == pytest.approx({"total": 3.25, "heat": 1.625})
    log = CsvLog(tmp_path / "log.csv")
    log.write({"phase": "train", "epoch": 0, "heat": 0.5, "total": 1.0})
    log.write({"phase": "val", "epoch": 0, "total": 2.0})
    log.write({"phase": "train", "epoch": 1, "heat": 0.25, "total": 0.75})
    header = (tmp_path / "log.csv").read_text().splitlines()[0].split(",")
    assert header[: len(CsvLog.LEAD)] == list(CsvLog.LEAD) and header[-2:] == ["total", "heat"]
    assert CsvLog(tmp_path / "log.csv").columns == header  # reopened: same columns
    assert last_train_total(tmp_path / "log.csv") == pytest.approx(0.75)
    assert last_train_total(tmp_path / "none.csv") is None
