"""Shared rendering: BEV images, segmentation maps and oriented boxes as RGB pictures.

Every image here is a uint8 RGB NumPy array of shape (H, W, 3).

Orientation. Images are built and drawn on in **array coordinates**, the BEV grid's own:
row r grows with +x (forward), column c with +y (left), exactly as
:class:`~coopmap.bev.geometry.BEVGeometry` maps metres to cells. For people,
:func:`to_display` then turns the array so that **+x points up and +y points left** (the
robot looks up the page, its left is the page's left); that is a rotation by 180 degrees,
``img[::-1, ::-1]``. Text drawn by :func:`draw_boxes` is pre-rotated so that it reads
upright after :func:`to_display`. :func:`hstack_images` works on display images.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from coopmap.bev.geometry import BEVGeometry
from coopmap.boxes import Boxes
from coopmap.classes import CLASSES, NUM_SEG_CLASSES, seg_palette
from coopmap.errors import InputError

__all__ = [
    "HEIGHT_COLORMAP",
    "bev_to_rgb",
    "blend",
    "colorize",
    "draw_boxes",
    "hstack_images",
    "save_png",
    "seg_to_rgb",
    "to_display",
]

Color = tuple[int, int, int]


def _turbo_lut() -> np.ndarray:
    """(256, 3) uint8 'turbo' colour map (polynomial fit by A. Mikhailov, Google, 2019)."""
    t = np.linspace(0.0, 1.0, 256)
    powers = np.stack([np.ones_like(t), t, t**2, t**3, t**4, t**5], axis=1)  # [256, 6]
    coeffs = np.array(
        [
            [0.13572138, 4.61539260, -42.66032258, 132.13108234, -152.94239396, 59.28637943],
            [0.09140261, 2.19418839, 4.84296658, -14.18503333, 4.27729857, 2.82956604],
            [0.10667330, 12.64194608, -60.58204836, 110.36276771, -89.90310912, 27.34824973],
        ]
    )
    return (np.clip(powers @ coeffs.T, 0.0, 1.0) * 255).round().astype(np.uint8)


HEIGHT_COLORMAP: np.ndarray = _turbo_lut()
"""(256, 3) uint8: colour of a normalised height 0 (blue, floor) .. 1 (red, top of window)."""


def colorize(values: np.ndarray, lo: float = 0.0, hi: float = 1.0) -> np.ndarray:
    """(...,) numbers -> (..., 3) uint8 through :data:`HEIGHT_COLORMAP` over [lo, hi]."""
    v = (np.asarray(values, dtype=np.float32) - lo) / max(hi - lo, 1e-12)
    return HEIGHT_COLORMAP[(np.clip(np.nan_to_num(v), 0.0, 1.0) * 255).astype(np.uint8)]


def bev_to_rgb(bev: np.ndarray, min_brightness: float = 0.55) -> np.ndarray:
    """Render a BEV image for people, in array coordinates.

    Args:
        bev: (3, H, W) float ``[intensity, height, density]`` as :func:`coopmap.bev.encode`
            makes it.
        min_brightness: brightness of a cell holding a single point; a saturated cell
            (density 1) is at full brightness.

    Returns:
        (H, W, 3) uint8: occupied cells coloured by their height (turbo: blue low, red
        high), brighter with more points; empty cells black. Row = +x, column = +y.
    """
    bev = np.asarray(bev)
    if bev.ndim != 3 or bev.shape[0] != 3:
        raise InputError(
            f"bev must be (3, H, W) [intensity, height, density], got shape {bev.shape}"
        )
    height, density = bev[1], bev[2]
    # skip turbo's darkest blues so that floor-level cells stay visible on black
    rgb = colorize(0.12 + 0.88 * height).astype(np.float32)
    gain = np.where(
        density > 0, min_brightness + (1.0 - min_brightness) * np.clip(density, 0, 1), 0.0
    )
    return (rgb * gain[..., None]).round().astype(np.uint8)


def seg_to_rgb(class_map: np.ndarray) -> np.ndarray:
    """(h, w) segmentation values (0 background, id + 1 per class) -> (h, w, 3) uint8 class colours."""
    seg = np.asarray(class_map)
    if seg.ndim != 2 or seg.dtype.kind not in "iu":
        raise InputError(f"class_map must be an (h, w) integer array, got {seg.dtype} {seg.shape}")
    if seg.size and (seg.min() < 0 or seg.max() >= NUM_SEG_CLASSES):
        raise InputError(
            f"class_map values must lie in 0..{NUM_SEG_CLASSES - 1}, got {seg.min()}..{seg.max()}"
        )
    return seg_palette()[seg]


def blend(base: np.ndarray, overlay: np.ndarray, alpha: float = 0.5) -> np.ndarray:
    """Mix ``overlay`` over ``base`` (same (H, W, 3) shape) where the overlay is not black."""
    if base.shape != overlay.shape:
        raise InputError(f"cannot blend images of shapes {base.shape} and {overlay.shape}")
    mask = overlay.any(axis=-1, keepdims=True)
    mixed = (1 - alpha) * base.astype(np.float32) + alpha * overlay.astype(np.float32)
    return np.where(mask, mixed, base).round().astype(np.uint8)


def _font(size: int = 11) -> ImageFont.ImageFont | ImageFont.FreeTypeFont:
    try:
        return ImageFont.load_default(size=size)
    except TypeError:  # Pillow < 10.1 has no sized default font
        return ImageFont.load_default()


def _paste_text_upside_down(
    img: Image.Image, text: str, row: float, col: float, color: Color
) -> None:
    """Write ``text`` so it reads upright after :func:`to_display`, its top-left at (row, col) on screen."""
    font = _font()
    left, top, right, bottom = (round(v) for v in font.getbbox(text))
    w, h = right - left + 2, bottom - top + 2
    tile = Image.new("RGBA", (w, h), (0, 0, 0, 160))
    ImageDraw.Draw(tile).text((1 - left, 1 - top), text, fill=(*color, 255), font=font)
    tile = tile.rotate(180)
    # on screen the label's top-left is (row, col) in array terms; rotated, it is the tile's bottom-right
    x0, y0 = round(col) - w + 1, round(row) - h + 1
    img.paste(tile, (x0, y0), tile)


def _box_color(color: Color | Sequence[Color] | None, cls: int, k: int) -> Color:
    """The colour of box ``k``: the class colour, the one colour given, or the k-th one."""
    if color is None:
        return CLASSES[cls].color
    first = color[0]
    chosen = color if isinstance(first, int | np.integer) else color[k]
    r, g, b = (int(v) for v in chosen)  # type: ignore[union-attr,arg-type]
    return (r, g, b)


def draw_boxes(
    img: np.ndarray,
    boxes: Boxes,
    geometry: BEVGeometry,
    color: Color | Sequence[Color] | None = None,
    width: int = 2,
    labels: bool = True,
) -> np.ndarray:
    """Draw oriented box footprints on an image in array coordinates; returns a new image.

    Args:
        img: (H, W, 3) uint8, array coordinates (row = +x, column = +y). ``geometry``'s
            region is stretched over the whole image, so H x W may differ from its grid
            (e.g. a 152 x 152 segmentation map with the 608 x 608 geometry).
        boxes: boxes in the sensor frame of ``geometry``, metres.
        color: one RGB colour for all boxes, one per box, or None for the class colours.
        width: line width, pixels.
        labels: write the class name (and the score when below 1) next to each box,
            upright after :func:`to_display`.

    Each box is its footprint polygon and a heading tick from its centre to the middle of
    its front edge.
    """
    if img.ndim != 3 or img.shape[2] != 3:
        raise InputError(f"img must be (H, W, 3) uint8, got shape {img.shape}")
    grid = geometry.scaled(img.shape[0], img.shape[1])
    pil = Image.fromarray(np.ascontiguousarray(img, dtype=np.uint8))
    if len(boxes) == 0:
        return np.asarray(pil).copy()
    draw = ImageDraw.Draw(pil)
    corners = grid.metres_to_pixels(boxes.corners_bev())  # [N, 4, 2] (row, col)
    centres = grid.metres_to_pixels(boxes.xy)  # [N, 2]
    front = (corners[:, 0] + corners[:, 3]) / 2  # front-left and front-right corners
    for k in range(len(boxes)):
        c = _box_color(color, int(boxes.cls[k]), k)
        poly = [(float(p[1]), float(p[0])) for p in corners[k]]  # PIL wants (col, row)
        draw.line([*poly, poly[0]], fill=c, width=width, joint="curve")
        draw.line(
            [(centres[k, 1], centres[k, 0]), (front[k, 1], front[k, 0])],
            fill=c,
            width=max(1, width - 1),
        )
        if labels:
            text = CLASSES[int(boxes.cls[k])].name
            if boxes.score[k] < 1.0:
                text += f" {boxes.score[k]:.2f}"
            # on screen the label sits under the box (smaller x = smaller row), left-aligned
            # with it (the screen's left is the largest column)
            low_row = float(corners[k, :, 0].min()) - 2
            high_col = float(corners[k, :, 1].max())
            _paste_text_upside_down(pil, text, low_row, high_col, c)
    return np.asarray(pil).copy()


def to_display(img: np.ndarray) -> np.ndarray:
    """Array coordinates (row = +x, column = +y) -> picture with +x up and +y left.

    Works on (H, W) and (H, W, C) arrays; returns a contiguous copy.
    """
    return np.ascontiguousarray(np.asarray(img)[::-1, ::-1])


def hstack_images(
    images: Sequence[np.ndarray], pad: int = 4, titles: Sequence[str] | None = None
) -> np.ndarray:
    """Put display images side by side on black, tops aligned, ``pad`` pixels apart.

    Grey (H, W) images become RGB; ``titles`` (one per image) are written in a bar above.
    """
    if not images:
        raise InputError("hstack_images needs at least one image")
    if titles is not None and len(titles) != len(images):
        raise InputError(f"got {len(titles)} titles for {len(images)} images")
    rgb = [np.repeat(im[..., None], 3, axis=2) if im.ndim == 2 else im for im in images]
    bar = 16 if titles else 0
    h = max(im.shape[0] for im in rgb) + bar
    w = sum(im.shape[1] for im in rgb) + pad * (len(rgb) - 1)
    canvas = np.zeros((h, w, 3), dtype=np.uint8)
    x = 0
    for im in rgb:
        canvas[bar : bar + im.shape[0], x : x + im.shape[1]] = im
        x += im.shape[1] + pad
    if titles:
        pil = Image.fromarray(canvas)
        draw = ImageDraw.Draw(pil)
        x = 0
        for im, title in zip(rgb, titles, strict=True):
            draw.text((x + 3, 2), title, fill=(230, 230, 230), font=_font(12))
            x += im.shape[1] + pad
        canvas = np.asarray(pil).copy()
    return canvas


def save_png(path: str | Path, img: np.ndarray) -> Path:
    """Write a uint8 (H, W, 3) or (H, W) image as PNG, creating parent folders; return the path."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    arr = np.asarray(img)
    if arr.dtype != np.uint8:
        raise InputError(f"save_png needs a uint8 image, got {arr.dtype}")
    Image.fromarray(arr).save(p, format="PNG")
    return p
