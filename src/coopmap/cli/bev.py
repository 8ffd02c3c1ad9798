"""``coopmap bev``: render a point cloud's bird's-eye view as a PNG."""

from __future__ import annotations

from pathlib import Path

import typer

from coopmap.errors import ConfigError, PointCloudError

__all__ = ["register", "render_bev_png"]


def render_bev_png(
    scan: Path, out: Path, ground_relative: bool = False, config: str | None = None
) -> dict[str, object]:
    """Read ``scan``, encode it, write the display picture to ``out``; return a summary."""
    import numpy as np

    from coopmap.bev import BEVGeometry, encode, ground_level
    from coopmap.config import load_config, preset_path
    from coopmap.io import read_points
    from coopmap.viz import bev_to_rgb, save_png, to_display

    geometry = BEVGeometry()
    if config is not None:
        path = Path(config) if Path(config).is_file() else preset_path(config, "bev")
        geometry = load_config(BEVGeometry, path)
    points = read_points(scan)
    bev = encode(points, geometry, ground_relative=ground_relative)
    save_png(out, to_display(bev_to_rgb(bev)))
    ground = ground_level(points, geometry) if ground_relative else geometry.min_z
    return {
        "points": len(points),
        "occupied cells": int(np.count_nonzero(bev[2])),
        "grid": f"{geometry.rows} x {geometry.cols}",
        "z window (m)": f"[{ground:.3f}, {ground + geometry.z_range:.3f}]"
        if ground is not None
        else "-",
        "written": str(out),
    }


def register(app: typer.Typer) -> None:
    @app.command("bev")
    def bev_command(
        scan: Path = typer.Argument(
            ..., help="Point cloud: .pcd, .bin (KITTI float32 x 4) or .npy."
        ),
        out: Path = typer.Option(Path("bev.png"), "--out", "-o", help="PNG to write."),
        ground_relative: bool = typer.Option(
            False,
            "--ground-relative",
            help="Take the lowest point in the region as the floor (for sensors not 0.5 m high).",
        ),
        config: str = typer.Option(
            None,
            "--config",
            "-c",
            help="BEV geometry: a YAML file or a preset of configs/bev (paper, fast).",
        ),
    ) -> None:
        """Render the bird's-eye view of SCAN as a picture: +x (forward) up, +y (left) left.

        Colour is the height of the highest point in a cell (blue floor .. red 3.5 m up),
        brightness the number of points in it.

        Examples:

            coopmap bev src/coopmap/data/real/xt32_office.pcd --ground-relative --out xt32.png

            coopmap bev scan.bin --config fast --out scan.png
        """
        if not scan.is_file():
            raise PointCloudError(f"scan file {scan} does not exist")
        if out.suffix.lower() != ".png":
            raise ConfigError(f"--out must name a .png file, got {out}")
        from rich.console import Console
        from rich.table import Table

        summary = render_bev_png(scan, out, ground_relative, config)
        table = Table(title=f"BEV of {scan.name}", show_header=False)
        for key, value in summary.items():
            table.add_row(key, str(value))
        Console().print(table)
