"""scripts/ship_model.py: the ship rule and the model card it writes."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest
from script_loader import load_script

from coopmap.classes import CLASS_NAMES

DATASET = "coopmap generate --out data/rand --num 900 --seed 0 --split train"


def _metrics(map50: float, seg: float, table_ap: float = 0.5) -> dict[str, Any]:
    ap = dict.fromkeys(CLASS_NAMES, 0.9) | {"table": table_ap}
    std = {"ap@0.5": ap, "map@0.5": map50, "map@0.1:0.9": map50 - 0.2, "map@0.5:0.95": 0.4}
    return {
        "detection": {"standard": std, "paper": dict(std)},
        "segmentation": {
            "miou_without_background": seg,
            "per_class": {c: {"iou": seg} for c in CLASS_NAMES},
        },
        "segmentation_fused": {"miou_without_background": seg + 0.05},
        "segmentation_argmax": {"miou_without_background": seg - 0.1},
        "detection_counts": {"counts": {c: {"gt": 10} for c in CLASS_NAMES}},
    }


def _run(tmp_path: Path) -> Path:
    run = tmp_path / "run"
    run.mkdir()
    (run / "log.csv").write_text(
        "phase,epoch,iteration,step,lr,samples_per_s,wall_s,total\n"
        "train,0,10,5,1e-4,1.5,60.0,1.8\n"
        "train,0,20,10,1e-4,1.7,120.0,1.7\n"
        "val,0,20,10,1e-5,,150.0,1.75\n"
    )
    cfg = {
        "preset": "fast",
        "seed": 6,
        "amp": True,
        "amp_cpu": False,
        "threads": 1,
        "init_weights": "shipped",
        "seg_loss": "lovasz+wce",
        "optim": {"lr": 1e-4, "min_lr_factor": 0.1},
        "data": {"batch_size": 8, "effective_batch": 16, "workers": 1, "max_val_samples": 160},
    }
    (run / "config.yaml").write_text(json.dumps(cfg))  # JSON is YAML
    return run


def _evals(tmp_path: Path, new: dict[str, Any], old: dict[str, Any]) -> list[str]:
    for name, m in (("new", new), ("old", old)):
        (tmp_path / name).mkdir(exist_ok=True)
        (tmp_path / name / "metrics.json").write_text(json.dumps(m))
    return ["--eval", "nominal", str(tmp_path / "new"), str(tmp_path / "old")]


def test_run_facts_read_the_log_and_config(tmp_path: Path) -> None:
    facts = load_script("ship_model").run_facts(_run(tmp_path))
    assert (facts.iterations, facts.optimizer_steps, facts.samples) == (20, 10, 160)
    assert facts.wall_min == pytest.approx(2.5)
    assert facts.samples_per_s == pytest.approx(1.6)
    assert facts.val_totals == [1.75]


def test_a_run_that_does_not_beat_the_shipped_model_is_not_shipped(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "models" / "coopmap_fast.pt"
    out.parent.mkdir()
    out.write_bytes(b"the shipped weights")
    args = ["--run", str(_run(tmp_path)), "--recipe", "r", "--dataset", DATASET, "--out", str(out)]
    rc = load_script("ship_model").main(
        args + _evals(tmp_path, _metrics(0.8480, 0.48), _metrics(0.8483, 0.46))
    )
    assert rc == 1
    assert "mAP@0.5 0.8480 on 'nominal', the shipped model 0.8483" in capsys.readouterr().err
    assert out.read_bytes() == b"the shipped weights"  # nothing written
    assert not (out.parent / "README.md").exists()


def test_the_card_has_before_after_rows_goals_and_per_class_figures(tmp_path: Path) -> None:
    mod = load_script("ship_model")
    facts = mod.run_facts(_run(tmp_path))
    text = mod.card(
        facts,
        [("nominal", _metrics(0.86, 0.50), _metrics(0.85, 0.47))],
        recipe="cpu_rand6",
        dataset=DATASET,
        train_samples=mod._samples(DATASET),
        arch="resnet18 backbone",
        parts={"backbone": 100, "neck": 20},
        size_mb=22.5,
        shipped=True,
        limits="- CPU-bound.",
    )
    assert "| nominal | before | 0.850 | 0.650 | 0.400 | 0.850 | 0.370 | 0.470 | 0.520 |" in text
    assert "| nominal | this | 0.860 | 0.660 | 0.400 | 0.860 | 0.400 | 0.500 | 0.550 |" in text
    assert "160 samples (0.18 epochs)" in text  # 20 x 8 of 900
    assert "fp32" in text and "120 parameters (backbone 100, neck 20)" in text
    assert "Adam 1e-4, cosine to 1e-5" in text and "loads by default" in text
    assert "**not reached** (0.8600 / 0.4000 / 0.5000; below 0.70: table 50.0)" in text
    assert "| table | 50.0 -> 50.0 | 47.0 -> 50.0 |" in text
    assert text.rstrip().endswith("- CPU-bound.")
    facts.config["init_weights"] = "runs/rand9/best.pt"  # a candidate's warm start
    again = mod.card(
        facts,
        [("nominal", _metrics(0.86, 0.50), _metrics(0.85, 0.47))],
        recipe="cpu_rand6",
        dataset=DATASET,
        train_samples=900,
        arch="resnet18 backbone",
        parts={"backbone": 100},
        size_mb=22.5,
        shipped=True,
    )
    assert "a warm restart of the checkpoint `runs/rand9/best.pt`" in again


def test_the_train_split_size_comes_from_the_dataset_command() -> None:
    mod = load_script("ship_model")
    assert mod._samples(DATASET) == 900
    with pytest.raises(ValueError, match="no --num N"):
        mod._samples("coopmap generate --out data/rand")
