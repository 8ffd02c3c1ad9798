"""The ``coopmap`` command line.

Each subcommand lives in its own module ``coopmap.cli.<name>`` that defines
``register(app)``; the modules import only typer at import time and load the heavy
libraries (torch, open3d, rclpy) inside the command, after the arguments are checked.
:data:`COMMANDS` is the explicit registry (command -> module, in ``--help`` order); a
module that is missing or lacks ``register`` fails at import, never silently.

Errors: :func:`main` turns a :class:`coopmap.errors.CoopmapError` (and the few expected
operating-system errors in :data:`USER_ERRORS`: a missing or unwritable file) into one
red line on stderr and exit code 2, with no traceback; everything else is a bug and
propagates. Only entry points (this module's commands) set process-wide state such as
torch's thread count.
"""

from __future__ import annotations

import importlib
import sys
from collections.abc import Sequence

import typer
from rich.console import Console
from rich.text import Text

from coopmap import __version__
from coopmap.errors import CoopmapError

__all__ = ["COMMANDS", "USER_ERRORS", "app", "main", "register_commands", "run"]

COMMANDS: dict[str, str] = {
    "demo": "coopmap.cli.demo",
    "bev": "coopmap.cli.bev",
    "generate": "coopmap.cli.generate",
    "show": "coopmap.cli.show",
    "train": "coopmap.cli.train",
    "evaluate": "coopmap.cli.evaluate",
    "detect": "coopmap.cli.detect",
    "export": "coopmap.cli.export",
    "map": "coopmap.cli.map",
    "ros": "coopmap.cli.ros",
    "bag": "coopmap.cli.bag",
}
"""The command registry: command (group) name -> module defining ``register(app)``."""

USER_ERRORS: tuple[type[BaseException], ...] = (
    CoopmapError,
    FileNotFoundError,
    IsADirectoryError,
    NotADirectoryError,
    PermissionError,
)
"""Errors that are the user's to fix: one line on stderr and exit code 2, no traceback."""

err_console = Console(stderr=True)


def _hide_flag_types() -> None:
    """Typer >= 0.20 prints a ``<bool>`` type beside every on/off flag in ``--help``; a
    flag takes no value, so show none (the one place this is set)."""
    from typer.core import TyperOption

    shown = TyperOption.display_type_rich

    def display_type_rich(self: TyperOption, ctx: object) -> str | None:
        return None if self.is_flag else shown(self, ctx)  # type: ignore[arg-type]

    TyperOption.display_type_rich = display_type_rich  # type: ignore[method-assign]


_hide_flag_types()

app = typer.Typer(
    name="coopmap",
    help="Multi-robot LiDAR perception for industrial halls: BEV detection, segmentation and a fused semantic map.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)


def _version(value: bool) -> None:
    if value:
        typer.echo(f"coopmap {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: bool = typer.Option(
        False, "--version", callback=_version, is_eager=True, help="Print the version and exit."
    ),
) -> None:
    """coopmap command line."""


def register_commands(target: typer.Typer, commands: dict[str, str] = COMMANDS) -> None:
    """Add every registered command module's commands to ``target``.

    Raises:
        ModuleNotFoundError: a registered module does not exist (never skipped).
        AttributeError: a module has no ``register``.
    """
    for module_name in commands.values():
        importlib.import_module(module_name).register(target)


register_commands(app)


def _one_line(err: BaseException) -> str:
    """``err`` as one line: its message with newlines folded (the type if it has none)."""
    text = " ".join(str(err).split())
    return text or type(err).__name__


def _is_user_error(err: BaseException) -> bool:
    """A :data:`USER_ERRORS` error, or a pydantic ``ValidationError`` (a config built from
    options); pydantic is only looked up if something already imported it."""
    if isinstance(err, USER_ERRORS):
        return True
    pydantic = sys.modules.get("pydantic")
    return pydantic is not None and isinstance(err, pydantic.ValidationError)


def run(argv: Sequence[str] | None = None) -> int:
    """Run the command line on ``argv`` (default ``sys.argv[1:]``); return the exit code.

    A :data:`USER_ERRORS` error prints ``error: <message>`` on stderr and returns 2.
    """
    try:
        app(args=list(argv) if argv is not None else None, standalone_mode=True)
    except SystemExit as done:  # click exits itself: success, --help, usage errors (2)
        code = done.code
        if code is None or isinstance(code, int):
            return code or 0
        err_console.print(str(code), markup=False, highlight=False, soft_wrap=True)
        return 1
    except Exception as err:
        if not _is_user_error(err):
            raise
        line = Text.assemble(("error:", "bold red"), " ", _one_line(err))
        err_console.print(line, highlight=False, soft_wrap=True)
        return 2
    return 0


def main(argv: Sequence[str] | None = None) -> None:
    """Console-script entry point: :func:`run`, then exit with its code."""
    sys.exit(run(argv))
