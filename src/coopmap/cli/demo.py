"""``coopmap demo``: the main job on its embedded default (``make demo`` runs it)."""

from __future__ import annotations

from pathlib import Path

import typer

__all__ = ["interim_demo", "register"]

DEMO_OUT = Path("demo_out")


def interim_demo(out_dir: Path = DEMO_OUT) -> Path:
    """The interim demo: the real XT-32 scan's BEV as ``<out_dir>/bev_xt32.png``; returns the path.

    This is the most complete pipeline that exists so far (point cloud -> BEV image);
    the end-to-end demo replaces it.
    """
    from rich.console import Console
    from rich.table import Table

    from coopmap.cli.bev import render_bev_png
    from coopmap.paths import shared_dir

    console = Console()
    console.print(
        "[bold]coopmap interim demo[/]: reads the real Hesai XT-32 scan and writes its "
        "bird's-eye view (the end-to-end demo comes later)."
    )
    scan = shared_dir() / "data" / "real" / "xt32_office.pcd"
    out = out_dir / "bev_xt32.png"
    summary = render_bev_png(scan, out, ground_relative=True)
    table = Table(title="interim demo: XT-32 scan -> BEV", show_header=False)
    for key, value in {"scan": str(scan), **summary}.items():
        table.add_row(key, str(value))
    console.print(table)
    return out


def register(app: typer.Typer) -> None:
    @app.command("demo")
    def demo_command(
        out_dir: Path = typer.Option(DEMO_OUT, "--out-dir", help="Folder for the demo's outputs."),
    ) -> None:
        """Run the demo on its embedded default data (today: the real XT-32 scan -> BEV PNG).

        Example:

            coopmap demo --out-dir demo_out
        """
        interim_demo(out_dir)
