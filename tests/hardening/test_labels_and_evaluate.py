"""Label files and evaluation batches: bad labels rejected, missing labels counted, exit 2."""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest
from samples import GEO, write_split

from coopmap.bev.geometry import BEVGeometry
from coopmap.boxes import Boxes
from coopmap.cli import main
from coopmap.dataset import DatasetSplit, read_label_file
from coopmap.errors import DatasetError
from coopmap.evaluate import evaluate_split


@pytest.mark.parametrize(
    ("line", "match"),
    [
        ("0 1 1 0 -1 0 1.7 0", r"w = -1, l = 0 must be > 0"),
        ("0 1 1 0 0.5 0 1.7 0", r"w = 0.5, l = 0 must be > 0"),
        ("0 1 1 0 nan 1 1.7 0", r"w = nan, l = 1 must be > 0"),
        ("0 1 1 0 1 1", r"expected 8 values"),
        ("0 1 1 0 x 1 1 0", r"non-numeric value"),
    ],
)
def test_bad_label_lines(tmp_path: Path, line: str, match: str) -> None:
    p = tmp_path / "l.txt"
    p.write_text("0 1 1 0 0.5 0.5 1.7 0\n" + line + "\n")
    with pytest.raises(DatasetError, match=rf"l\.txt:2: .*{match}"):
        read_label_file(p)


def test_label_of_random_bytes_and_long_lines(tmp_path: Path) -> None:
    p = tmp_path / "l.txt"
    p.write_bytes(b"0 1 " + os.urandom(200) + b"\xff\xfe")
    with pytest.raises(DatasetError, match="is not a text label file"):
        read_label_file(p)
    p.write_text("0 1 " + "x" * 100_000 + "\n")
    with pytest.raises(DatasetError) as exc:
        read_label_file(p)
    assert len(str(exc.value)) < 400


def test_split_check_names_the_bad_sample(tmp_path: Path) -> None:
    root = write_split(tmp_path / "s", 4)
    DatasetSplit(root).check()
    (root / "label" / "000002.txt").write_text("0 1 2 3 nope\n")
    (root / "lidar" / "000003.bin").write_bytes(b"\0" * 7)
    with pytest.raises(DatasetError, match=r"2 of 4 samples are invalid; first: .*000002\.txt:1"):
        DatasetSplit(root).check()
    DatasetSplit(root).check(limit=2)  # the first two are fine


@dataclass
class _Empty:
    boxes: Boxes = field(default_factory=Boxes.empty)
    class_map: np.ndarray = field(default_factory=lambda: np.zeros((32, 32), np.int64))
    output_geometry: BEVGeometry = field(default_factory=lambda: GEO.downsampled(4))
    timings: dict[str, float] = field(default_factory=dict)


def test_missing_and_bad_samples_are_counted_skips(tmp_path: Path) -> None:
    root = write_split(tmp_path / "s", 5)
    (root / "label" / "000001.txt").unlink()  # scan without labels
    (root / "label" / "000003.txt").write_bytes(b"\xff\xfe\x00garbage")
    split = DatasetSplit(root)
    assert split.unlabelled == ["000001"] and len(split) == 4
    res = evaluate_split(split, lambda pts: _Empty(), progress=False)
    assert res.n_samples == 3
    skipped = {s["sample"]: s["reason"] for s in res.info["skipped"]}
    assert skipped.keys() == {"000001", "000003"}
    assert skipped["000001"] == "no label file" and "not a text label file" in skipped["000003"]


def test_cli_evaluate_goes_on_and_exits_2(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    import torch

    from coopmap.model import build_model, save_checkpoint

    torch.manual_seed(0)
    save_checkpoint(tmp_path / "w.pt", build_model("fast", geometry=BEVGeometry(rows=64, cols=64)))
    root = write_split(tmp_path / "s", 4)
    (root / "label" / "000002.txt").unlink()
    (root / "label" / "000000.txt").write_text("0 1 1 0 -1 0 1.7 0\n")
    out = tmp_path / "eval"
    with pytest.raises(SystemExit) as exc:
        main(
            [
                "evaluate",
                "--data",
                str(root),
                "--weights",
                str(tmp_path / "w.pt"),
                "--out",
                str(out),
            ]
        )
    assert exc.value.code == 2
    err = " ".join(capsys.readouterr().err.split())
    assert "2 of 4 samples skipped" in err and "the scores cover the other 2" in err
    assert (out / "metrics.json").is_file()
    assert sorted(p.name for p in (out / "detections").iterdir()) == ["000001.txt", "000003.txt"]
