"""``coopmap show``: one dataset sample as a picture (BEV with boxes | segmentation | instances)."""

from __future__ import annotations

from pathlib import Path

import typer

__all__ = ["register", "render_sample"]

EPILOG = """Examples:

  coopmap show data/test --index 0 --out sample.png

  coopmap show synth_depot_dataset/test --index 12 --out s.png --layout authors

The picture has +x (forward) up and +y (left) left: the BEV (colour = height, brightness =
point count) with the label boxes, the segmentation ground truth (class colours) with the
same boxes, and the instance map when the split has one.
"""


def render_sample(
    split_dir: Path, index: int, out: Path, layout: str = "auto"
) -> dict[str, object]:
    """Render sample ``index`` of ``split_dir`` to ``out``; return a summary for the table."""
    import numpy as np

    from coopmap.bev.encode import encode
    from coopmap.classes import CLASS_NAMES, instance_palette
    from coopmap.dataset import DatasetSplit
    from coopmap.errors import DatasetError
    from coopmap.viz import bev_to_rgb, draw_boxes, hstack_images, save_png, seg_to_rgb, to_display

    split = DatasetSplit(split_dir, layout=layout)
    if not -len(split) <= index < len(split):
        raise DatasetError(f"--index {index} is out of range: {split_dir} has {len(split)} samples")
    s = split[index]
    g = split.geometry
    from coopmap.ground import level_points

    pts = s.points if s.floor is None else level_points(s.points, s.floor)  # labels: levelled
    panels = [to_display(draw_boxes(bev_to_rgb(encode(pts, g)), s.boxes, g))]
    titles = [f"{s.name}: BEV + {len(s.boxes)} boxes"]
    if s.seg is not None:
        panels.append(to_display(draw_boxes(seg_to_rgb(s.seg), s.boxes, g, labels=False)))
        titles.append("segmentation (full footprints)")
    if s.instances is not None:
        n = int(s.instances.max()) + 1
        panels.append(to_display(instance_palette(max(n, 2))[s.instances]))
        titles.append("instances")
    save_png(out, hstack_images(panels, titles=titles))
    counts = np.bincount(s.boxes.cls, minlength=len(CLASS_NAMES))
    return {
        "sample": f"{split_dir}/{s.name} ({split.layout} layout)",
        "points": len(s.points),
        "boxes": ", ".join(f"{CLASS_NAMES[c]} x{k}" for c, k in enumerate(counts) if k) or "-",
        "written": str(out),
    }


def show(
    split_dir: Path = typer.Argument(..., help="A split directory, e.g. data/test."),
    index: int = typer.Option(0, "--index", "-i", help="Sample index (in sorted name order)."),
    out: Path = typer.Option(Path("sample.png"), "--out", "-o", help="PNG to write."),
    layout: str = typer.Option(
        "auto", "--layout", help="auto, coopmap or authors (see coopmap.dataset)."
    ),
) -> None:
    """Render one sample: BEV and boxes, segmentation, instances, side by side."""
    from rich.console import Console
    from rich.table import Table

    summary = render_sample(split_dir, index, out, layout)
    table = Table(show_header=False)
    for k, v in summary.items():
        table.add_row(k, str(v))
    Console().print(table)


def register(app: typer.Typer) -> None:
    app.command("show", epilog=EPILOG)(show)
