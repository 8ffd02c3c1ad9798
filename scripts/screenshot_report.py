#!/usr/bin/env python3
"""Screenshots of a coopmap report page with headless Chromium, to look at.

    python scripts/screenshot_report.py demo_out/report.html --out shots/
    python scripts/screenshot_report.py map_out/report.html --out shots/ --name map

Writes OUT/<stem>_full.png (the whole page at --width CSS pixels, blank bottom trimmed)
and OUT/<stem>_NN.png, the page cut into --tile-height slices (an image viewer shows
them at full size). Needs a Chromium (``apt-get install chromium``); not a dependency of
coopmap. Exit code 2 when no browser is found.
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
from PIL import Image

BROWSERS = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")


def find_browser() -> str | None:
    """The first Chromium-like browser on PATH, or None."""
    return next((p for b in BROWSERS if (p := shutil.which(b))), None)


def screenshot(
    page: Path, png: Path, width: int = 1400, height: int = 12000, browser: str | None = None
) -> Path:
    """One headless Chromium screenshot of ``page`` at ``width`` x ``height`` CSS pixels,
    trimmed below the last non-background row; returns ``png``."""
    exe = browser or find_browser()
    if exe is None:
        raise FileNotFoundError("no Chromium found (apt-get install chromium)")
    with tempfile.TemporaryDirectory(prefix="coopmap_shot_") as profile:
        cmd = [
            exe, "--headless", "--no-sandbox", "--disable-gpu", "--hide-scrollbars",
            "--force-device-scale-factor=1", f"--user-data-dir={profile}",
            f"--window-size={width},{height}", f"--screenshot={png}",
            page.resolve().as_uri(),
        ]  # fmt: skip
        subprocess.run(cmd, check=True, capture_output=True, timeout=120)
    img = np.asarray(Image.open(png).convert("RGB"))
    rows = np.nonzero((img != img[-1][None]).any(axis=(1, 2)))[0]  # rows unlike the last
    last = int(rows.max()) + 24 if len(rows) else img.shape[0]
    Image.fromarray(img[: min(last, img.shape[0])]).save(png)
    return png


def tiles(png: Path, tile_height: int) -> list[Path]:
    """Cut ``png`` into slices of ``tile_height`` rows: ``<stem minus _full>_NN.png``."""
    img = Image.open(png)
    stem = png.stem.removesuffix("_full")
    out = []
    for k, top in enumerate(range(0, img.height, tile_height)):
        p = png.with_name(f"{stem}_{k:02d}.png")
        img.crop((0, top, img.width, min(top + tile_height, img.height))).save(p)
        out.append(p)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("report", type=Path, help="report.html of coopmap demo or coopmap map")
    ap.add_argument("--out", type=Path, default=Path("screens"), help="folder for the PNGs")
    ap.add_argument("--width", type=int, default=1400, help="page width, CSS pixels")
    ap.add_argument("--tile-height", type=int, default=1400, help="rows per slice")
    ap.add_argument("--name", default=None, help="file stem (default: the report's folder name)")
    args = ap.parse_args(argv)
    if find_browser() is None:
        print("error: no Chromium on PATH (apt-get install chromium)", file=sys.stderr)
        return 2
    page = args.report
    if page.suffix != ".html":
        print(f"error: {page} is not an .html report", file=sys.stderr)
        return 2
    args.out.mkdir(parents=True, exist_ok=True)
    stem = args.name or args.report.resolve().parent.name
    full = screenshot(page, args.out / f"{stem}_full.png", args.width)
    for p in [full, *tiles(full, args.tile_height)]:
        print(p)
    return 0


if __name__ == "__main__":
    sys.exit(main())
