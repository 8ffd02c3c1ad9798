"""Render every asset class and variant to PNG contact sheets, for a person to judge them.

Each cell shows one asset in three orthographic views at a common scale (100 px/m):
top (x up, y left, as in a BEV image), side (seen from +y: x right, z up) and front (seen
from +x: y left, z up). Faces are drawn back to front (painter's algorithm), shaded by
their normal and brightened by their reflectivity.

Usage:
    .venv/bin/python scripts/render_assets.py --out /tmp/assets --seed 0
writes ``classes.png`` (every class and variant), ``people.png`` (8 body shapes through a
walking cycle, standing and carrying) and ``hall.png`` (top view of a hall with clutter).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import typer
from PIL import Image, ImageDraw

from coopmap.classes import CLASSES
from coopmap.sim.assets import (
    BODY_SHAPES,
    Asset,
    make_asset,
    make_clutter,
    make_hall,
    make_person,
    variants,
)

PX_PER_M = 100.0
VIEW = 240  # px per view
LIGHT = np.array([0.4, 0.3, 0.85]) / np.linalg.norm([0.4, 0.3, 0.85])

# view name -> (image-right axis, image-up axis, towards-viewer axis) as unit vectors
VIEWS: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]] = {
    "top": (np.array([0.0, -1.0, 0.0]), np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.0, 1.0])),
    "side": (np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.0, 1.0]), np.array([0.0, 1.0, 0.0])),
    "front": (np.array([0.0, -1.0, 0.0]), np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0])),
}


def render_view(
    asset: Asset,
    view: str,
    color: tuple[int, int, int],
    size: tuple[int, int] = (VIEW, VIEW),
    px_per_m: float = PX_PER_M,
    centre: np.ndarray | None = None,
) -> Image.Image:
    """Orthographic rendering of ``asset`` in ``view``; (H, W) = ``size`` px."""
    right, up, toward = VIEWS[view]
    v = np.asarray(asset.mesh.vertices)
    f = np.asarray(asset.mesh.faces)
    tri = v[f]  # (F, 3, 3)
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)
    if centre is None:
        lo, hi = v.min(axis=0), v.max(axis=0)
        centre = (lo + hi) / 2
    u_px = (tri - centre) @ right * px_per_m + size[0] / 2
    v_px = size[1] / 2 - (tri - centre) @ up * px_per_m
    depth = (tri @ toward).mean(axis=1)
    shade = 0.35 + 0.65 * np.abs(n @ LIGHT)
    bright = 0.55 + 0.45 * asset.reflectivity
    rgb = np.clip(np.asarray(color)[None, :] * (shade * bright)[:, None], 0, 255).astype(int)
    img = Image.new("RGB", size, (250, 250, 250))
    draw = ImageDraw.Draw(img)
    for i in np.argsort(depth):
        poly = list(zip(u_px[i].tolist(), v_px[i].tolist(), strict=True))
        draw.polygon(poly, fill=tuple(rgb[i]))
    return img


def cell(asset: Asset, color: tuple[int, int, int]) -> Image.Image:
    """Top, side and front views side by side with a caption."""
    out = Image.new("RGB", (3 * VIEW + 8, VIEW + 30), (255, 255, 255))
    lo = np.asarray(asset.mesh.vertices).min(axis=0)
    hi = np.asarray(asset.mesh.vertices).max(axis=0)
    centre = (lo + hi) / 2
    for k, view in enumerate(VIEWS):
        out.paste(render_view(asset, view, color, centre=centre), (k * (VIEW + 4), 30))
    w, l_, h = asset.dims
    ImageDraw.Draw(out).text(
        (4, 4),
        f"{asset.name}  w {w:.2f} l {l_:.2f} h {h:.2f} m  {len(asset.mesh.faces)} faces",
        fill=(0, 0, 0),
    )
    return out


def sheet(cells: list[Image.Image], cols: int) -> Image.Image:
    """Grid of equally sized cells."""
    cw, ch = cells[0].size
    rows = (len(cells) + cols - 1) // cols
    img = Image.new("RGB", (cols * cw, rows * ch), (255, 255, 255))
    for i, c in enumerate(cells):
        img.paste(c, ((i % cols) * cw, (i // cols) * ch))
    return img


def main(
    out: Path = typer.Option(Path("/tmp/assets"), help="Output folder for the PNG sheets."),
    seed: int = typer.Option(0, help="Random seed."),
) -> None:
    """Write classes.png, people.png and hall.png under OUT."""
    out.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(seed)
    cells = []
    for info in CLASSES:
        for v in variants(info.id):
            cells.append(cell(make_asset(info.id, rng, v), info.color))
    for _ in range(4):
        cells.append(cell(make_clutter(rng), (120, 120, 120)))
    sheet(cells, 4).save(out / "classes.png")

    people = []
    for s in range(len(BODY_SHAPES)):
        for phase in (0.0, 0.25):
            people.append(
                cell(make_person(np.random.default_rng(s), s, phase, "walk"), CLASSES[0].color)
            )
        people.append(
            cell(make_person(np.random.default_rng(s), s, None, "stand"), CLASSES[0].color)
        )
        people.append(
            cell(make_person(np.random.default_rng(s), s, 0.6, "carry"), CLASSES[0].color)
        )
    sheet(people, 4).save(out / "people.png")

    hall = make_hall(np.random.default_rng(seed))
    size = (700, 900)
    img = Image.new("RGB", size, (250, 250, 250))
    for a in hall[1:]:
        layer = render_view(a, "top", (90, 110, 140), size, px_per_m=20.0, centre=np.zeros(3))
        mask = Image.eval(layer.convert("L"), lambda p: 255 if p < 245 else 0)
        img.paste(layer, (0, 0), mask)
    img.save(out / "hall.png")
    typer.echo(f"wrote {out / 'classes.png'}, {out / 'people.png'}, {out / 'hall.png'}")


if __name__ == "__main__":
    typer.run(main)
