"""Bounded configuration loading: alias bombs, huge values in messages, scenario limits, NaN."""

from __future__ import annotations

import time
from pathlib import Path

import pytest

from coopmap.cli import main
from coopmap.config import MAX_CONFIG_BYTES, short_repr
from coopmap.errors import ConfigError, ScenarioError
from coopmap.scenario.config import load_scenario_config
from coopmap.scenario.world import load_scenario

GOOD = """name: probe
duration: {duration}
rate_hz: {rate}
hall: {{size_x: {hall}, size_y: 20.0, resolution: {res}}}
robots:
  - name: r1
    motion: {{type: {motion}}}
"""
STATIC = "static, pose: [{x}, 0.0, 0.0]"


def _scenario(tmp_path: Path, **kw: object) -> Path:
    values = {"duration": 2.0, "rate": 10.0, "hall": 20.0, "res": 0.1, "x": 0.0, **kw}
    values.setdefault("motion", STATIC.format(x=values["x"]))
    p = tmp_path / "s.yaml"
    p.write_text(GOOD.format(**values))
    return p


def _bomb(levels: int, key: str = "name") -> str:
    lines = ["a0: &a0 [x, x, x, x, x, x, x, x, x]"]
    for k in range(1, levels + 1):
        lines.append(f"a{k}: &a{k} [" + ", ".join([f"*a{k - 1}"] * 9) + "]")
    return "\n".join([*lines, f"{key}: *a{levels}"]) + "\n"


def test_the_valid_probe_scenario_loads(tmp_path: Path) -> None:
    cfg = load_scenario_config(_scenario(tmp_path))
    assert cfg.duration == 2.0 and cfg.hall.resolution == 0.1


@pytest.mark.parametrize("key", ["name", "robots", "actors"])
def test_alias_bomb_fails_fast(tmp_path: Path, key: str) -> None:
    (tmp_path / "bomb.yaml").write_text(_bomb(9, key))  # 9^10 leaves once expanded
    assert (tmp_path / "bomb.yaml").stat().st_size < 1024
    t0 = time.process_time()  # CPU time: a loaded machine does not fail it, a blow-up does
    with pytest.raises(ConfigError, match="once YAML aliases are expanded"):
        load_scenario_config(tmp_path / "bomb.yaml")
    assert time.process_time() - t0 < 5.0


def test_recursive_alias_fails_fast(tmp_path: Path) -> None:
    (tmp_path / "r.yaml").write_text("name: &a [*a, *a]\n")
    with pytest.raises(ConfigError, match="aliases"):
        load_scenario_config(tmp_path / "r.yaml")


def test_small_bomb_message_is_short(tmp_path: Path) -> None:
    (tmp_path / "bomb.yaml").write_text(_bomb(4))  # 9^5 = 59049 leaves: below the limit
    with pytest.raises(ConfigError) as exc:
        load_scenario_config(tmp_path / "bomb.yaml")
    text = str(exc.value)
    assert "name: Input should be a valid string" in text
    assert len(text) < 2000 and max(len(line) for line in text.splitlines()) < 400


def test_short_repr_is_bounded() -> None:
    big: list = ["x" * 10_000]
    for _ in range(30):
        big = [big] * 9
    t0 = time.process_time()  # CPU time (see above)
    text = short_repr(big)
    assert len(text) <= 200 and time.process_time() - t0 < 1.0
    assert short_repr("abc") == "'abc'"


def test_large_deep_and_binary_files(tmp_path: Path) -> None:
    (tmp_path / "big.yaml").write_bytes(b"#" * (MAX_CONFIG_BYTES + 10))
    with pytest.raises(ConfigError, match="larger than"):
        load_scenario_config(tmp_path / "big.yaml")
    (tmp_path / "deep.yaml").write_text("name: " + "[" * 50_000 + "]" * 50_000 + "\n")
    with pytest.raises(ConfigError, match=r"deep|YAML"):
        load_scenario_config(tmp_path / "deep.yaml")
    (tmp_path / "bin.yaml").write_bytes(b"name: \xff\xfe\x00")
    with pytest.raises(ConfigError, match="not UTF-8"):
        load_scenario_config(tmp_path / "bin.yaml")


@pytest.mark.parametrize(
    ("kw", "match"),
    [
        ({"duration": "1.0e12"}, "duration: Input should be less than or equal to 3600"),
        ({"rate": "1.0e9"}, "rate_hz: Input should be less than or equal to 100"),
        ({"duration": 3600, "rate": 100}, "ticks, more than 100000"),
        ({"hall": "1.0e7"}, "size_x: Input should be less than or equal to 500"),
        ({"res": "1.0e-6"}, "resolution: Input should be greater than or equal to 0.01"),
        ({"hall": 500, "res": 0.01}, "cells, more than"),
        ({"x": ".nan"}, "pose.0: Input should be a finite number"),
        ({"x": ".inf"}, "pose.0: Input should be a finite number"),
        ({"duration": ".nan"}, "duration: Input should be a finite number"),
        (
            {"motion": "velocity, pose: [0, 0, 0], commands: [{vx: 1, duration: 1.0e-9}]"},
            "commands.0.duration: Input should be greater than or equal to 0.001",
        ),
    ],
)
def test_scenario_limits(tmp_path: Path, kw: dict, match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        load_scenario_config(_scenario(tmp_path, **kw))


def test_duration_override_is_validated() -> None:
    with pytest.raises(ScenarioError, match="got nan"):
        load_scenario("paper1", duration=float("nan"))
    with pytest.raises(ConfigError, match="less than or equal to 3600"):
        load_scenario("paper1", duration=1e12)
    assert load_scenario("paper1", duration=1.0).config.duration == 1.0


@pytest.mark.parametrize(
    ("argv", "match"),
    [
        (["map", "--duration", "nan"], "--duration must be > 0 s, got nan"),
        (["map", "--threads", "0"], "--threads must be >= 1, got 0"),
        (["bag", "record", "x", "--duration", "nan"], "--duration must be a finite number"),
        (["ros", "ticks", "--duration", "nan", "--out", "t.npz"], "--duration must be > 0"),
    ],
)
def test_cli_nan_options_are_one_line(tmp_path: Path, capsys, argv: list, match: str) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(SystemExit) as exc:
        main([*argv, *(["--out", str(tmp_path / "o")] if argv[0] == "map" else [])])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert match in " ".join(err.split()) and "Traceback" not in err


def test_cli_alias_bomb_is_one_error(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    (tmp_path / "bomb.yaml").write_text(_bomb(9))
    t0 = time.monotonic()
    with pytest.raises(SystemExit) as exc:
        main(["map", "--scenario", str(tmp_path / "bomb.yaml"), "--out", str(tmp_path / "o")])
    assert exc.value.code == 2 and time.monotonic() - t0 < 30
    assert "aliases are expanded" in capsys.readouterr().err
