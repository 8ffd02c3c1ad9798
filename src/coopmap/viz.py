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
from typing import Any

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from coopmap.bev.geometry import BEVGeometry
from coopmap.boxes import Boxes
from coopmap.classes import CLASSES, NUM_SEG_CLASSES, OBSTACLE, invalid_seg_values, seg_palette
from coopmap.errors import InputError

__all__ = [
    "HEIGHT_COLORMAP",
    "LABEL_SIZE",
    "OBSTACLE_COLOR",
    "STATIC_LEGEND",
    "bev_to_rgb",
    "blend",
    "class_legend",
    "colorize",
    "draw_boxes",
    "error_plot",
    "font",
    "hstack_images",
    "map_figure",
    "save_png",
    "seg_to_rgb",
    "stamp_label",
    "to_display",
]

Color = tuple[int, int, int]
OBSTACLE_COLOR: Color = (110, 110, 110)
"""Grey of the :data:`~coopmap.classes.OBSTACLE` cells of a published segmentation."""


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
    """(h, w) segmentation values (0 background, id + 1 per class, and
    :data:`~coopmap.classes.OBSTACLE` of a published map) -> (h, w, 3) uint8 class
    colours, obstacles :data:`OBSTACLE_COLOR` grey."""
    seg = np.asarray(class_map)
    if seg.ndim != 2 or seg.dtype.kind not in "iu":
        raise InputError(f"class_map must be an (h, w) integer array, got {seg.dtype} {seg.shape}")
    obstacle = seg == OBSTACLE
    if invalid_seg_values(seg).any():
        raise InputError(
            f"class_map values must lie in 0..{NUM_SEG_CLASSES - 1} or be {OBSTACLE}, "
            f"got {seg.min()}..{seg[~obstacle].max(initial=0)}"
        )
    rgb: np.ndarray = seg_palette()[np.where(obstacle, 0, seg)]
    rgb[obstacle] = OBSTACLE_COLOR
    return rgb


def blend(base: np.ndarray, overlay: np.ndarray, alpha: float = 0.5) -> np.ndarray:
    """Mix ``overlay`` over ``base`` (same (H, W, 3) shape) where the overlay is not black."""
    if base.shape != overlay.shape:
        raise InputError(f"cannot blend images of shapes {base.shape} and {overlay.shape}")
    mask = overlay.any(axis=-1, keepdims=True)
    mixed = (1 - alpha) * base.astype(np.float32) + alpha * overlay.astype(np.float32)
    return np.where(mask, mixed, base).round().astype(np.uint8)


def font(size: int = 13) -> ImageFont.ImageFont | ImageFont.FreeTypeFont:
    """Pillow's bundled scalable font at ``size`` pixels (its bitmap font on Pillow < 10.1)."""
    try:
        return ImageFont.load_default(size=size)
    except TypeError:  # Pillow < 10.1 has no sized default font
        return ImageFont.load_default()


_font = font
LABEL_SIZE = 14
"""Pixel size of box labels and panel titles (read at half size on a report page)."""


def _paste_text_upside_down(
    img: Image.Image, text: str, row: float, col: float, color: Color
) -> None:
    """Write ``text`` so it reads upright after :func:`to_display`, its top-left at (row, col) on screen."""
    f = font(LABEL_SIZE)
    left, top, right, bottom = (round(v) for v in f.getbbox(text))
    w, h = right - left + 4, bottom - top + 4
    tile = Image.new("RGBA", (w, h), (0, 0, 0, 190))
    ImageDraw.Draw(tile).text((2 - left, 2 - top), text, fill=(*color, 255), font=f)
    tile = tile.rotate(180)
    # on screen the label's top-left is (row, col) in array terms; rotated, it is the tile's bottom-right
    x0, y0 = round(col) - w + 1, round(row) - h + 1
    # keep the whole label inside the picture (a box at the border keeps its label)
    x0 = min(max(x0, 0), max(img.width - w, 0))
    y0 = min(max(y0, 0), max(img.height - h, 0))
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
    bar = LABEL_SIZE + 10 if titles else 0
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
            draw.text((x + 4, 4), title, fill=(235, 235, 235), font=font(LABEL_SIZE + 2))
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


# --------------------------------------------------------------------------- map figures
Legend = Sequence[tuple[Color, str]]

STATIC_LEGEND: tuple[tuple[Color, str], ...] = (
    ((255, 255, 255), "free (static map)"),
    ((40, 40, 40), "wall / rack"),
    ((160, 160, 160), "unknown"),
)
"""The static map's shades under the fused layers (:mod:`coopmap.mapping.render`)."""


def class_legend(class_ids: Sequence[int]) -> list[tuple[Color, str]]:
    """(colour, ``"<id>: <name>"``) of each class id, in id order (label-file ids)."""
    return [(CLASSES[c].color, f"{c}: {CLASSES[c].display}") for c in sorted(set(class_ids))]


def _nice_step(span: float, target: int = 5) -> float:
    raw = span / max(target, 1)
    mag = 10 ** np.floor(np.log10(max(raw, 1e-9)))
    return float(min((1, 2, 5, 10), key=lambda m: abs(m * mag - raw)) * mag)


def map_figure(
    img: np.ndarray,
    extent: tuple[float, float, float, float],
    legend: Legend = (),
    title: str | None = None,
    min_size: int = 600,
    text_size: int = 16,
) -> np.ndarray:
    """A map picture with axes in metres, a scale bar and a colour legend.

    Args:
        img: (H, W, 3) uint8 map in display orientation (x to the right, y up; row 0 is
            the largest y), e.g. ``for_display(builder.render("semantic"))``.
        extent: (x_min, x_max, y_min, y_max) of the image in the map frame, metres.
        legend: (colour, text) entries, drawn as swatches right of the map.
        title: text above the map.
        min_size: the map is scaled up (nearest neighbour, whole factors) until its
            longer side has at least this many pixels.
        text_size: pixel size of the text.

    Returns:
        (H', W', 3) uint8 on white: the map framed by ticks every 1, 2 or 5 m (labelled
        in metres), "x (m)" / "y (m)", a scale bar in the lower left corner of the map,
        and the legend.
    """
    arr = np.asarray(img, np.uint8)
    if arr.ndim != 3 or arr.shape[2] != 3:
        raise InputError(f"map_figure needs an (H, W, 3) image, got shape {arr.shape}")
    x0, x1, y0, y1 = (float(v) for v in extent)
    if not (x1 > x0 and y1 > y0):
        raise InputError(f"extent must be (x_min, x_max, y_min, y_max), got {extent}")
    k = max(1, -(-min_size // max(arr.shape[:2])))
    arr = np.repeat(np.repeat(arr, k, axis=0), k, axis=1)
    h, w = arr.shape[:2]
    f, fs = font(text_size), font(text_size - 2)
    left, top, bottom = (
        3 * text_size + 14,
        (2 * text_size if title else text_size // 2),
        2 * text_size + 22,
    )
    swatch = text_size
    leg_w = 0
    if legend:
        leg_w = 24 + swatch + max(round(f.getlength(t)) for _, t in legend) + 16
    canvas = Image.new("RGB", (left + w + 12 + leg_w, top + h + bottom), (255, 255, 255))
    canvas.paste(Image.fromarray(arr), (left, top))
    d = ImageDraw.Draw(canvas)
    d.rectangle([left - 1, top - 1, left + w, top + h], outline=(0, 0, 0))
    sx, sy = w / (x1 - x0), h / (y1 - y0)
    step = _nice_step(max(x1 - x0, y1 - y0))
    for v in np.arange(np.ceil(x0 / step) * step, x1 + 1e-9, step):
        px = left + (v - x0) * sx
        d.line([(px, top + h), (px, top + h + 6)], fill=(0, 0, 0), width=1)
        d.text((px, top + h + 8), f"{v:g}", fill=(0, 0, 0), font=fs, anchor="mt")
    for v in np.arange(np.ceil(y0 / step) * step, y1 + 1e-9, step):
        py = top + h - (v - y0) * sy
        d.line([(left - 7, py), (left - 1, py)], fill=(0, 0, 0), width=1)
        d.text((left - 9, py), f"{v:g}", fill=(0, 0, 0), font=fs, anchor="rm")
    d.text((left + w / 2, top + h + text_size + 12), "x (m)", fill=(0, 0, 0), font=f, anchor="mt")
    d.text((4, top + h / 2), "y", fill=(0, 0, 0), font=f, anchor="lm")
    d.text((4, top + h / 2 + text_size), "(m)", fill=(0, 0, 0), font=fs, anchor="lm")
    if title:
        d.text((left, 4), title, fill=(0, 0, 0), font=f)
    _scale_bar(d, left + 12, top + h - 14, step * sx, f"{step:g} m", fs)
    for i, (color, text) in enumerate(legend):
        ly = top + 4 + i * (swatch + 8)
        lx = left + w + 24
        d.rectangle([lx, ly, lx + swatch, ly + swatch], fill=tuple(color), outline=(0, 0, 0))
        d.text((lx + swatch + 8, ly + swatch / 2), text, fill=(0, 0, 0), font=f, anchor="lm")
    return np.asarray(canvas).copy()


def _scale_bar(
    d: ImageDraw.ImageDraw, x: float, y: float, length: float, text: str, f: Any
) -> None:
    """A black-and-white bar of ``length`` pixels from (x, y) with its label above."""
    d.rectangle([x - 4, y - 22, x + length + 4, y + 6], fill=(255, 255, 255), outline=(0, 0, 0))
    d.rectangle([x, y - 2, x + length, y + 2], fill=(0, 0, 0))
    d.text((x + length / 2, y - 4), text, fill=(0, 0, 0), font=f, anchor="mb")


def stamp_label(img: np.ndarray, text: str, size: int = 18) -> np.ndarray:
    """``text`` in white on a dark box in the top-left corner of ``img`` (e.g. a GIF frame's
    time), readable over any background; returns a new (H, W, 3) uint8 image."""
    pil = Image.fromarray(np.ascontiguousarray(img, dtype=np.uint8))
    d = ImageDraw.Draw(pil)
    f = font(size)
    l, t, r, b = d.textbbox((8, 6), text, font=f)  # noqa: E741
    d.rectangle([l - 5, t - 4, r + 5, b + 4], fill=(0, 0, 0))
    d.text((8, 6), text, fill=(255, 255, 255), font=f)
    return np.asarray(pil).copy()


def error_plot(
    errors: Sequence[dict[str, float]], width: int = 860, panel_height: int = 200
) -> np.ndarray:
    """The localisation errors over a run as two panels sharing the time axis: x and y
    errors (m) above, yaw error (rad) below (the paper's Figure 5).

    Args:
        errors: per tick ``{"stamp" (s), "x_err", "y_err" (m), "yaw_err" (rad)}``.
        width: image width, pixels; panel_height: height of each panel, pixels.

    Returns:
        (H, W, 3) uint8 on white.
    """
    if not errors:
        raise InputError("error_plot needs at least one tick of errors")
    t = np.array([e["stamp"] for e in errors], np.float64)
    f, fs = font(15), font(13)
    pad_l, pad_r, pad_t, gap, pad_b = 78, 20, 30, 34, 44
    h = pad_t + 2 * panel_height + gap + pad_b
    img = Image.new("RGB", (width, h), (255, 255, 255))
    d = ImageDraw.Draw(img)
    t0, t1 = float(t.min()), float(max(t.max(), t.min() + 1e-6))
    panels = (
        ("error (m)", (("x", (200, 30, 30)), ("y", (30, 110, 200)))),
        ("yaw error (rad)", (("yaw", (30, 140, 60)),)),
    )
    for p, (unit, series) in enumerate(panels):
        y_top = pad_t + p * (panel_height + gap)
        vals = [np.array([e[f"{k}_err"] for e in errors], np.float64) for k, _ in series]
        top = max(1e-3, max(float(np.nanmax(v)) for v in vals) * 1.15)
        box = (pad_l, y_top, width - pad_r, y_top + panel_height)
        _panel_axes(d, box, (t0, t1), top, unit, fs, time_labels=p == 1)
        for (_, color), v in zip(series, vals, strict=True):
            xs = pad_l + (t - t0) / (t1 - t0) * (box[2] - box[0])
            ys = box[3] - v / top * panel_height
            if len(v) > 1:
                d.line(list(zip(xs.tolist(), ys.tolist(), strict=True)), fill=color, width=2)
        x = box[2] - 10
        for (name, color), v in reversed(list(zip(series, vals, strict=True))):
            label = f"{name}  mean {float(np.mean(v)):.3f}"
            x -= round(f.getlength(label)) + 34
            d.line([(x, y_top + 14), (x + 22, y_top + 14)], fill=color, width=3)
            d.text((x + 26, y_top + 14), label, fill=(0, 0, 0), font=f, anchor="lm")
    d.text((width / 2, h - 4), "time (s)", fill=(0, 0, 0), font=f, anchor="mb")
    d.text((pad_l, 4), "localisation error of the matched instances", fill=(0, 0, 0), font=f)
    return np.asarray(img).copy()


def _panel_axes(
    d: ImageDraw.ImageDraw,
    box: tuple[float, float, float, float],
    trange: tuple[float, float],
    top: float,
    unit: str,
    f: Any,
    time_labels: bool,
) -> None:
    """Frame, horizontal grid, value ticks and (on the lower panel) time ticks."""
    x0, y0, x1, y1 = box
    d.rectangle([x0, y0, x1, y1], outline=(0, 0, 0))
    vstep = _nice_step(top, 4)
    for v in np.arange(0.0, top + 1e-12, vstep):
        py = y1 - v / top * (y1 - y0)
        d.line([(x0, py), (x1, py)], fill=(225, 225, 225))
        d.text((x0 - 6, py), f"{v:.3g}", fill=(0, 0, 0), font=f, anchor="rm")
    d.text((8, y0 - 4), unit, fill=(0, 0, 0), font=f, anchor="ls")
    t0, t1 = trange
    tstep = _nice_step(t1 - t0, 8)
    for v in np.arange(np.ceil(t0 / tstep) * tstep, t1 + 1e-9, tstep):
        px = x0 + (v - t0) / (t1 - t0) * (x1 - x0)
        d.line([(px, y1), (px, y1 + 5)], fill=(0, 0, 0))
        if time_labels:
            d.text((px, y1 + 7), f"{v:g}", fill=(0, 0, 0), font=f, anchor="mt")


_MAP_TITLES = {
    "instance": "fused map, instance mode: ids beside the instances, robots by name",
    "semantic": "fused map, semantic mode: class colours",
    "truth": "ground truth, semantic",
    "occupancy": "occupancy: the OccupancyGrid of /map",
}
_OCCUPANCY_LEGEND: tuple[tuple[Color, str], ...] = (
    ((254, 254, 254), "free (0)"),
    ((0, 0, 0), "occupied (100)"),
    ((205, 205, 205), "unknown (-1)"),
)


def map_picture(
    img: np.ndarray,
    static_map: Any,
    kind: str,
    class_ids: Sequence[int] = (),
    stamp: float | None = None,
) -> np.ndarray:
    """:func:`map_figure` of one of the map builder's pictures over ``static_map``.

    Args:
        img: (rows*k, cols*k, 3) uint8 or (rows*k, cols*k) grey display image of the
            static map's grid (:func:`coopmap.mapping.for_display`, k >= 1).
        static_map: a :class:`coopmap.mapping.StaticMap` (origin, resolution, shape).
        kind: "instance", "semantic", "truth" or "occupancy" (title and legend).
        class_ids: the classes of the scenario, for the semantic legends.
        stamp: the map's time, s, written in the title.
    """
    if kind not in _MAP_TITLES:
        raise InputError(f"unknown map kind {kind!r}; expected one of {', '.join(_MAP_TITLES)}")
    rgb = np.asarray(img, np.uint8)
    if rgb.ndim == 2:
        rgb = np.repeat(rgb[..., None], 3, axis=2)
    rows, cols = static_map.shape
    res = float(static_map.resolution)
    x0, y0 = float(static_map.origin[0]), float(static_map.origin[1])
    legend: list[tuple[Color, str]]
    if kind == "occupancy":
        legend = list(_OCCUPANCY_LEGEND)
    elif kind == "instance":
        legend = list(STATIC_LEGEND)
    else:
        legend = [*class_legend(class_ids), *STATIC_LEGEND]
    title = _MAP_TITLES[kind] + ("" if stamp is None else f", t = {stamp:.1f} s")
    return map_figure(rgb, (x0, x0 + cols * res, y0, y0 + rows * res), legend, title)
