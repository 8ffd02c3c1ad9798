"""Weights and ONNX files that are damaged, empty, text or not files; resume and bad samples."""

from __future__ import annotations

import gzip
import os
from pathlib import Path

import pytest
import torch
from samples import write_split

from coopmap.bev.geometry import BEVGeometry
from coopmap.cli import main
from coopmap.config import config_from_dict
from coopmap.dataset import DatasetSplit
from coopmap.errors import ConfigError, DatasetError, ModelError
from coopmap.model import OnnxModel, build_model, export_onnx, load_checkpoint, save_checkpoint
from coopmap.model.checkpoint import load_state_dict_checked
from coopmap.train import TrainConfig, train_model

TINY = BEVGeometry(rows=64, cols=64)


@pytest.fixture(scope="module")
def files(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    d = tmp_path_factory.mktemp("weights")
    torch.manual_seed(0)
    model = build_model("fast", geometry=TINY).eval()
    save_checkpoint(d / "ok.pt", model)
    save_checkpoint(d / "ok.pt.gz", model, compress=True)
    export_onnx(model, d / "ok.onnx")
    raw, gz, onnx = (
        (d / "ok.pt").read_bytes(),
        (d / "ok.pt.gz").read_bytes(),
        (d / "ok.onnx").read_bytes(),
    )
    out = {
        "text.pt": b"hello, these are not weights\n",
        "empty.pt": b"",
        "truncated.pt": raw[: len(raw) // 2],
        "truncated_gz.pt": gz[: len(gz) // 2],
        "gz_of_text.pt": gzip.compress(b"not torch"),
        "garbage.onnx": os.urandom(4096),
        "truncated.onnx": onnx[: len(onnx) // 2],
        "empty.onnx": b"",
    }
    paths = {"ok.pt": d / "ok.pt", "ok.onnx": d / "ok.onnx"}
    for name, data in out.items():
        (d / name).write_bytes(data)
        paths[name] = d / name
    os.mkfifo(d / "fifo.pt")
    (d / "dangling.pt").symlink_to(d / "nowhere.pt")
    paths["fifo.pt"], paths["dangling.pt"] = d / "fifo.pt", d / "dangling.pt"
    return paths


@pytest.mark.parametrize(
    ("name", "match"),
    [
        ("text.pt", r"not a PyTorch checkpoint \(it starts with b'hello, these are'"),
        ("empty.pt", r"it is empty \(0 bytes\)"),
        ("truncated.pt", r"damaged or truncated\?\): \w+"),
        ("truncated_gz.pt", r"a truncated gzip file"),
        ("gz_of_text.pt", r"not a PyTorch checkpoint"),
        ("fifo.pt", r"is a FIFO \(named pipe\), not a regular file"),
        ("dangling.pt", r"is a dangling symbolic link"),
    ],
)
def test_bad_weights_files(files: dict[str, Path], name: str, match: str) -> None:
    with pytest.raises(ModelError, match=match) as exc:
        load_checkpoint(files[name])
    assert "\n" not in str(exc.value) and len(str(exc.value)) < 500


@pytest.mark.parametrize("name", ["garbage.onnx", "truncated.onnx", "empty.onnx"])
def test_bad_onnx_files(files: dict[str, Path], name: str) -> None:
    with pytest.raises(
        ModelError, match=r"cannot load ONNX model .*damaged, truncated or not ONNX"
    ):
        OnnxModel(files[name])
    assert OnnxModel(files["ok.onnx"]).config is not None


@pytest.mark.parametrize("name", ["garbage.onnx", "text.pt", "empty.pt", "fifo.pt"])
def test_cli_detect_with_bad_weights_is_one_line(
    files: dict[str, Path], name: str, tmp_path: Path, capsys
) -> None:  # type: ignore[no-untyped-def]
    scan = tmp_path / "s.bin"
    scan.write_bytes(b"\0" * 160)
    with pytest.raises(SystemExit) as exc:
        main(["detect", str(scan), "--weights", str(files[name]), "--out", str(tmp_path / "o")])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error:") and "Traceback" not in err and len(err.splitlines()) <= 3


def test_state_dict_mismatch_is_counted_not_listed() -> None:
    small = build_model("fast", geometry=TINY)
    other = build_model("fast", geometry=TINY, head_channels=17)
    with pytest.raises(ModelError, match=r"^no fit: .* of another shape \(first [\w.]+: ") as exc:
        load_state_dict_checked(small, other.state_dict(), "no fit")
    assert len(str(exc.value)) < 400
    state = dict(small.state_dict())
    state.pop(next(iter(state)))
    state["extra.weight"] = torch.zeros(1)
    with pytest.raises(
        ModelError, match=r"1 tensors missing .*; 1 unexpected \(first extra\.weight\)"
    ):
        load_state_dict_checked(small, state, "no fit")


def _cfg(**kw: object) -> TrainConfig:
    base: dict = {
        "preset": "fast",
        "epochs": 1,
        "device": "cpu",
        "threads": 1,
        "log_every": 1,
        "max_iterations": 2,
        "tensorboard": False,
        "model_overrides": {"geometry": {"rows": 64, "cols": 64}},
        "data": {"batch_size": 1, "effective_batch": 1, "workers": 0},
        **kw,
    }
    return config_from_dict(TrainConfig, base)


def test_bad_label_in_train_split_stops_before_training(tmp_path: Path) -> None:
    root = tmp_path / "data"
    write_split(root / "train", 4)
    (root / "train" / "label" / "000002.txt").write_text("0 1 2 3 nope\n")
    with pytest.raises(DatasetError, match=r"1 of 4 samples are invalid; first: .*000002\.txt:1"):
        train_model(_cfg(), root, tmp_path / "run")
    assert not (tmp_path / "run" / "last.pt").exists()


class _Flaky(DatasetSplit):
    """A split whose sample 2 turns bad after the run started (a file damaged mid-epoch)."""

    def __getitem__(self, i: int):  # type: ignore[no-untyped-def, override]
        if i == 2:
            raise DatasetError(f"{self.root}/lidar/000002.bin: damaged")
        return super().__getitem__(i)


@pytest.mark.parametrize("workers", [0, 1])
def test_bad_sample_mid_epoch_keeps_last_pt(tmp_path: Path, workers: int) -> None:
    root = write_split(tmp_path / "data" / "train", 4)
    data = {"batch_size": 1, "effective_batch": 1, "workers": workers}
    cfg = _cfg(max_iterations=None, data=data)
    with pytest.raises(DatasetError, match=r"damaged \(training stopped; .*last\.pt kept") as exc:
        train_model(cfg, None, tmp_path / "run", train_source=_Flaky(root))
    assert "Traceback" not in str(exc.value) and "\n" not in str(exc.value)
    assert load_checkpoint(tmp_path / "run" / "last.pt")[1]["resume"]["batches_done"] >= 0


def test_resume_with_another_model_is_one_line(tmp_path: Path) -> None:
    root = tmp_path / "data"
    write_split(root / "train", 2)
    train_model(_cfg(), root, tmp_path / "run")
    other = _cfg(
        max_iterations=4,
        model_overrides={"geometry": {"rows": 64, "cols": 64}, "head_channels": 17},
    )
    with pytest.raises(
        (ModelError, ConfigError), match=r"--resume: .*last\.pt holds another model"
    ) as exc:
        train_model(other, root, tmp_path / "run", resume=True)
    assert "\n" not in str(exc.value) and len(str(exc.value)) < 600
