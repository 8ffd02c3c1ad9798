"""The ``coopmap`` command line.

Each subcommand lives in its own module ``coopmap.cli.<name>`` that defines
``register(app)``; the modules import only typer at import time and load the heavy
libraries (torch, open3d, rclpy) inside the command, after the arguments are checked.
Library errors (:class:`coopmap.errors.CoopmapError`) become a red one-line message and
exit code 2; nothing else is caught.
"""

from __future__ import annotations

import importlib
import sys

import typer
from rich.console import Console

from coopmap import __version__
from coopmap.errors import CoopmapError

__all__ = ["app", "main"]

# Explicit registry: module name under coopmap.cli, in --help order.
COMMAND_MODULES: tuple[str, ...] = (
    "demo",
    "bev",
    "generate",
    "show",
    "train",
    "evaluate",
    "detect",
    "export",
    "map",
    "ros",
    "bag",
)

err_console = Console(stderr=True)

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


def _register_all() -> None:
    for name in COMMAND_MODULES:
        try:
            module = importlib.import_module(f"coopmap.cli.{name}")
        except ModuleNotFoundError as err:
            if err.name == f"coopmap.cli.{name}":
                continue  # command not built yet
            raise
        module.register(app)


_register_all()


def main(argv: list[str] | None = None) -> None:
    """Console-script entry point."""
    try:
        app(args=argv, standalone_mode=True)
    except CoopmapError as err:
        err_console.print(f"[bold red]error:[/] {err}", highlight=False)
        sys.exit(2)
