"""``coopmap map``: argument errors become one-line messages; a tiny run writes its outputs."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from coopmap.cli import main

TINY = """\
name: tiny
duration: 1.0
hall: {{size_x: 12.0, size_y: 10.0, centre: [5.0, 0.0]}}
robots:
  - {{name: r1, lidar: {lidar}, motion: {{type: static, pose: [0.0, 0.0, 0.0]}}}}
actors:
  - {{name: box, class_name: pallet_box, motion: {{type: static, pose: [4.0, 0.5, 10.0]}}}}
evaluation: {{warmup: 0.5}}
"""


def err(capsys: pytest.CaptureFixture[str]) -> str:
    return " ".join(capsys.readouterr().err.split())  # rich wraps long lines


def run(argv: list[str]) -> int:
    with pytest.raises(SystemExit) as exc:
        main(argv)
    return int(exc.value.code or 0)


def test_bad_arguments_are_named(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert run(["map", "--detector", "radar", "--out", str(tmp_path)]) == 2
    assert "unknown detector 'radar'" in err(capsys)
    assert run(["map", "--scenario", "paper7", "--out", str(tmp_path)]) == 2
    assert "unknown scenario 'paper7'" in err(capsys)
    assert run(["map", "--duration", "-1", "--out", str(tmp_path)]) == 2
    assert "--duration must be > 0" in err(capsys)
    missing = tmp_path / "none.pt"
    assert (
        run(
            [
                "map",
                "--scenario",
                "paper1",
                "--detector",
                "cnn",
                "--weights",
                str(missing),
                "--out",
                str(tmp_path),
            ]
        )
        == 2
    )
    assert "does not exist" in err(capsys)


def test_tiny_run(tmp_path: Path) -> None:
    lidar = tmp_path / "light.yaml"
    lidar.write_text("name: light\nchannels: 32\nazimuth_steps: 1000\n")
    scenario = tmp_path / "tiny.yaml"
    scenario.write_text(TINY.format(lidar=lidar))
    out = tmp_path / "out"
    assert (
        run(["map", "--scenario", str(scenario), "--out", str(out), "--no-gif", "--seed", "3"]) == 0
    )
    m = json.loads((out / "metrics.json").read_text())
    assert m["scenario"] == "tiny" and m["seed"] == 3 and m["ticks"] == 10
    assert m["map"]["final"]["per_class"]["pallet_box"]["iou"] > 0.6
    assert not (out / "run.gif").exists() and (out / "report.md").is_file()


def test_several_scenarios_give_one_table(tmp_path: Path) -> None:
    lidar = tmp_path / "light.yaml"
    lidar.write_text("name: light\nchannels: 32\nazimuth_steps: 1000\n")
    files = []
    for name in ("tiny_a", "tiny_b"):
        files.append(tmp_path / f"{name}.yaml")
        files[-1].write_text(TINY.format(lidar=lidar).replace("name: tiny", f"name: {name}"))
    out = tmp_path / "out"
    argv = [
        "map",
        "--scenario",
        ",".join(map(str, files)),
        "--out",
        str(out),
        "--no-gif",
        "--duration",
        "0.6",
    ]
    assert run(argv) == 0
    assert (out / "tiny_a" / "metrics.json").is_file() and (out / "tiny_b" / "report.md").is_file()
    merged = json.loads((out / "metrics.json").read_text())
    assert merged["scenario"] == "tiny_a+tiny_b" and merged["ticks"] == 12
    assert "Table 3" in (out / "report.md").read_text()
