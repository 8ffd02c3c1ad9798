"""The model commands' help at 80 columns: every option listed, no word cut off."""

from __future__ import annotations

import re

import pytest
from typer.testing import CliRunner

from coopmap.cli import app
from coopmap.cli.options import reflow

OPTIONS = {
    "train": ["--data", "--out", "--config", "--resume", "--time-budget", "--threads"],
    "evaluate": ["--data", "--out", "--weights", "--score-threshold", "--all-gt", "--ground"],
    "detect": ["--out", "--weights", "--ground", "--tilt-deg", "--png", "--bag", "--topic"],
    "generate": ["--out", "--num", "--seed", "--split", "--shard"],
}


@pytest.mark.parametrize("command", sorted(OPTIONS))
def test_help_fits_80_columns_without_cut_words(command: str) -> None:
    out = CliRunner().invoke(app, [command, "--help"], env={"COLUMNS": "80"}, terminal_width=80)
    assert out.exit_code == 0, out.output
    assert "…" not in out.output
    assert max(len(line) for line in out.output.splitlines()) <= 80
    for option in OPTIONS[command]:
        assert re.search(rf"{option}\b", out.output), option


def test_reflow_joins_prose_and_keeps_examples() -> None:
    text = """Examples:

      coopmap x --a 1
      coopmap x --b 2

    One paragraph
    over two lines.
    """
    assert reflow(text) == (
        "Examples:\n\n  coopmap x --a 1\n  coopmap x --b 2\n\nOne paragraph over two lines."
    )
    assert reflow(None) == ""
