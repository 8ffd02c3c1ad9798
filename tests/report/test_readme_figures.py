"""scripts/readme_figures.py: the README table's rows from the commands' metrics.json."""

from __future__ import annotations

from script_loader import load_script


def _map(iou: float, yaw: float) -> dict:
    return {
        "map": {"mean_iou": iou},
        "localization": {"x_err": 0.02, "y_err": 0.01, "yaw_err": yaw},
    }


def test_cnn_sits_beside_the_papers_cnn_and_the_oracle_is_labelled() -> None:
    fig = load_script("readme_figures")
    ev = {
        "detection": {
            "standard": {"map@0.5": 0.77},
            "paper": {"map@0.5": 0.76, "map@0.1:0.9": 0.56, "map@0.5:0.95": 0.34},
        },
        "segmentation": {"miou_without_background": 0.27},
        "timings_ms": {"total": 84.0},
    }
    rows = fig.table(
        ev, _map(0.41, 0.73), _map(0.84, 0.02), {"tracking": {"id_switches": 0}}, 1.04,
        {"points": 64000.0, "bev_ms": 1.2, "pc2_ms": 0.008}, 300,
    )  # fmt: skip
    by_label = {r.split(" | ")[0].strip("| "): r for r in rows[2:]}
    cnn = by_label["merged map IoU, paper1 + paper2, **CNN** detections"]
    assert "| 41.0 % | 70.2 % (CNN) | [C] |" in cnn
    oracle = next(v for k, v in by_label.items() if "**oracle** detections" in k)
    assert "| 84.0 % | - (no oracle run) | [O] |" in oracle
    assert any("0.730 rad" in r and "0.135 rad (CNN)" in r for r in rows)
    assert any("300 scans" in r and "77.0 %" in r for r in rows)
    assert all(r.count("|") == 5 for r in rows)  # four columns everywhere
