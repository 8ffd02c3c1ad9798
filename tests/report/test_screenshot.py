"""A report page as a reader sees it: headless Chromium screenshot of report.html
(skipped without a Chromium; scripts/screenshot_report.py is the tool)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from PIL import Image
from script_loader import load_script

from coopmap.classes import CLASSES
from coopmap.report import Figure, Figures, Report, Section, Table
from coopmap.viz import class_legend, map_figure, save_png


@pytest.mark.timeout(180)
def test_report_page_screenshot_shows_the_map_legend_and_table(tmp_path: Path) -> None:
    shot = load_script("screenshot_report")
    if shot.find_browser() is None:
        pytest.skip("no Chromium on PATH (apt-get install chromium)")
    grid = np.full((100, 150, 3), 255, np.uint8)
    grid[40:60, 60:90] = CLASSES[6].color
    save_png(tmp_path / "map.png", map_figure(grid, (0.0, 15.0, 0.0, 10.0), class_legend([6])))
    report = Report(
        "screenshot check",
        sections=[
            Section(
                "maps",
                [
                    Figures([Figure("map.png", "a map", 640)]),
                    Table(["class", "IoU (%)"], [["6: Cart", "88.00"]]),
                ],
            )
        ],
    )
    (tmp_path / "report.html").write_text(report.to_html(tmp_path))
    png = shot.screenshot(tmp_path / "report.html", tmp_path / "page.png", width=1000, height=2000)
    img = np.asarray(Image.open(png).convert("RGB"))
    assert img.shape[1] == 1000 and 300 < img.shape[0] < 2000  # trimmed below the content
    cart = (img == np.array(CLASSES[6].color, np.uint8)).all(axis=-1)
    assert cart.sum() > 200  # the map's cart and its legend swatch are on the page
    tiles = shot.tiles(png, 400)
    assert len(tiles) == -(-img.shape[0] // 400) and all(p.is_file() for p in tiles)
