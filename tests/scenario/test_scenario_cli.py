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


def test_saved_detections_replay_to_the_same_map(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # the oracle's noisy detections saved once, replayed: the same metrics without the
    # source; with pose error too (applied after detection); another seed is refused
    lidar = tmp_path / "light.yaml"
    lidar.write_text("name: light\nchannels: 32\nazimuth_steps: 1000\n")
    scenario = tmp_path / "tiny.yaml"
    scenario.write_text(TINY.format(lidar=lidar))
    base = ["map", "--scenario", str(scenario), "--no-gif", "--seed", "3"]
    rec, rep = tmp_path / "rec", tmp_path / "rep"
    assert run([*base, "--save-detections", "--out", str(rec)]) == 0
    assert (rec / "detections.npz").is_file()
    assert run([*base, "--detector", "replay", "--replay", str(rec), "--out", str(rep)]) == 0
    a = json.loads((rec / "metrics.json").read_text())
    b = json.loads((rep / "metrics.json").read_text())
    assert b["source"] == "replay"
    for key in ("map", "localization", "tracking"):
        assert a[key] == b[key]
    pose = tmp_path / "pose"
    args = [*base, "--detector", "replay", "--replay", str(rec / "detections.npz")]
    assert run([*args, "--pose-error", "--out", str(pose)]) == 0
    assert json.loads((pose / "metrics.json").read_text())["pose_error"]["enabled"]
    capsys.readouterr()
    other = ["map", "--scenario", str(scenario), "--no-gif", "--seed", "4"]
    assert run([*other, "--detector", "replay", "--replay", str(rec), "--out", str(pose)]) == 2
    assert "recorded for scenario 'tiny' seed 3, this run is 'tiny' seed 4" in err(capsys)
    longer = [*args, "--duration", "2", "--out", str(tmp_path / "long")]
    assert run(longer) == 2
    assert "no detections of robot 'r1' at 1.000 s" in err(capsys)
    # the same name and seed, an edited scenario (an actor moved): refused, not replayed
    edited = tmp_path / "edited" / "tiny.yaml"
    edited.parent.mkdir()
    edited.write_text(TINY.format(lidar=lidar).replace("[4.0, 0.5, 10.0]", "[4.5, 0.5, 10.0]"))
    assert edited.read_text() != scenario.read_text()
    moved = ["map", "--scenario", str(edited), "--no-gif", "--seed", "3", "--detector", "replay"]
    assert run([*moved, "--replay", str(rec), "--out", str(tmp_path / "moved")]) == 2
    assert "recorded for another version of scenario 'tiny'" in err(capsys)


def test_replay_arguments_and_bad_files(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from coopmap.errors import ScenarioError
    from coopmap.scenario import ReplaySource

    assert run(["map", "--detector", "replay", "--out", str(tmp_path)]) == 2
    assert "--detector replay needs --replay" in err(capsys)
    assert run(["map", "--replay", str(tmp_path), "--out", str(tmp_path)]) == 2
    assert "--replay is for --detector replay, not 'oracle'" in err(capsys)
    with pytest.raises(ScenarioError, match="do not exist"):
        ReplaySource(tmp_path / "none.npz")
    junk = tmp_path / "junk.npz"
    junk.write_bytes(b"not a zip")
    with pytest.raises(ScenarioError, match="cannot read recorded detections"):
        ReplaySource(junk)
    import numpy as np

    other = tmp_path / "other.npz"
    np.savez(other, meta=np.array("{}"), robot=np.array(["r1"]))
    with pytest.raises(ScenarioError, match="not a detection recording: no stamp, start"):
        ReplaySource(other)
