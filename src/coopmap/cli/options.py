"""Command-line options shared by the model commands (``evaluate``, ``detect``).

Each option is an ``Annotated`` alias, declared once, so a command's signature lists one
short line per option and the help text of an option is the same in every command (the
default stays in the signature: ``score_threshold: ScoreThreshold = SCORE_THRESHOLD``).
Imports only typer (and the standard library).
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

__all__ = ["Device", "ScoreThreshold", "Weights", "check_weights", "reflow"]

Weights = Annotated[
    Path | None,
    typer.Option(
        "--weights", help="Model checkpoint (.pt) or exported .onnx; default: the shipped model."
    ),
]
Device = Annotated[str, typer.Option("--device", help="torch device, e.g. cpu or cuda.")]
ScoreThreshold = Annotated[
    float,
    typer.Option(
        "--score-threshold",
        min=0.0,
        max=1.0,
        help="Drop boxes with a lower confidence (the paper's 0.3).",
    ),
]


def check_weights(weights: Path | None) -> None:
    """Fail early, before the heavy imports, when ``--weights`` names no readable file.

    Raises:
        ModelError: the path is missing, a folder, a FIFO, a dangling link, ...
    """
    from coopmap.errors import ModelError, file_problem

    if weights is not None and (problem := file_problem(weights)) is not None:
        raise ModelError(f"--weights {weights} {problem}")


def reflow(text: str | None) -> str:
    """``text`` with each paragraph of prose on one line, for typer's help (which keeps
    line breaks): paragraphs are separated by blank lines; one with an indented line (an
    example command) is kept as it is. Docstring indentation is removed first."""
    import inspect

    paragraphs = inspect.cleandoc(text or "").split("\n\n")
    return "\n\n".join(
        p if any(line.startswith(" ") for line in p.splitlines()) else " ".join(p.split())
        for p in paragraphs
    )
