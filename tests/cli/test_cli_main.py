"""The ``coopmap`` entry point: the explicit command registry and the error mapping."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pydantic
import pytest
import typer
from typer.testing import CliRunner

import coopmap.cli as cli
from coopmap.errors import ConfigError

CLI_DIR = Path(cli.__file__).parent


def test_registry_names_every_command_module_and_each_registers() -> None:
    helpers = {"__init__", "__main__", "options"}  # options: shared option declarations
    modules = {p.stem for p in CLI_DIR.glob("*.py")} - helpers
    assert {m.rsplit(".", 1)[1] for m in cli.COMMANDS.values()} == modules
    result = CliRunner().invoke(cli.app, ["--help"], terminal_width=200)
    assert result.exit_code == 0, result.output
    for name in cli.COMMANDS:
        assert f" {name} " in result.output, name


def test_a_missing_command_module_fails_loudly() -> None:
    with pytest.raises(ModuleNotFoundError, match=r"coopmap\.cli\.no_such_command"):
        cli.register_commands(typer.Typer(), {"nope": "coopmap.cli.no_such_command"})
    with pytest.raises(AttributeError, match="register"):
        cli.register_commands(typer.Typer(), {"errors": "coopmap.errors"})


class Point(pydantic.BaseModel):
    x: float


@pytest.fixture
def failing_app(monkeypatch: pytest.MonkeyPatch) -> typer.Typer:
    """A stand-in app whose ``fail KIND`` command raises one kind of error."""
    app = typer.Typer(pretty_exceptions_enable=False)

    @app.command()
    def fail(kind: str) -> None:
        if kind == "config":
            raise ConfigError("configs/x.yaml: field [score]\n  must be <= 1, got 3")
        if kind == "missing":
            raise FileNotFoundError(2, "No such file or directory", "weights.pt")
        if kind == "pydantic":
            Point(x="not a number")  # type: ignore[arg-type]
        if kind == "bug":
            raise ZeroDivisionError("a bug")

    @app.command()
    def other() -> None:
        pass

    monkeypatch.setattr(cli, "app", app)
    return app


@pytest.mark.parametrize(
    ("kind", "message"),
    [
        ("config", "error: configs/x.yaml: field [score] must be <= 1, got 3"),
        ("missing", "error: [Errno 2] No such file or directory: 'weights.pt'"),
        ("pydantic", "error: 1 validation error for Point x Input should be a valid number"),
    ],
)
def test_user_errors_become_one_line_and_exit_2(
    failing_app: typer.Typer, kind: str, message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert cli.run(["fail", kind]) == 2
    err = capsys.readouterr().err
    assert err.strip().startswith(message) and len(err.strip().splitlines()) == 1
    assert "Traceback" not in err


def test_bugs_propagate_and_usage_errors_exit_2(
    failing_app: typer.Typer, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(ZeroDivisionError, match="a bug"):
        cli.run(["fail", "bug"])
    assert cli.run(["fail", "fine"]) == 0
    assert cli.run(["fail"]) == 2  # missing argument: click's message
    assert "Missing argument" in capsys.readouterr().err
    assert cli.run(["--help"]) == 0


def test_the_console_script_prints_no_traceback(tmp_path: Path) -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "coopmap", "detect", str(tmp_path / "none.pcd"), "--out", "o"],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
        cwd=tmp_path,
    )
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines() == [f"error: {tmp_path / 'none.pcd'} does not exist"]
