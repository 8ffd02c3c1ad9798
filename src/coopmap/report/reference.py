"""The paper's reference figures, in one place.

Every figure the reports set beside ours comes from here: Table 1 (synthetic test set:
per-pixel segmentation and AP@0.5 per class, the mAPs), Table 3 (the merged map of its
scenarios 1 and 2 with its CNN: per-pixel scores and localisation errors per class) and
Table 4 (per-stage timings on its GPU machine). Fractions are in [0, 1], errors in metres
and radians, times in seconds.
"""

from __future__ import annotations

__all__ = [
    "PAPER_HEADLINE",
    "PAPER_MAP",
    "PAPER_TABLE1",
    "PAPER_TABLE3",
    "PAPER_TABLE3_TOTAL",
    "PAPER_TABLE4",
    "TABLE4_STAGES",
]

PAPER_TABLE1: dict[str, tuple[float, float, float, float | None]] = {
    "background": (0.9972, 0.9983, 0.9955, None),
    "person": (0.6112, 0.7121, 0.4754, 0.8520),
    "trash_bin": (0.8135, 0.8660, 0.7260, 0.9871),
    "chair": (0.8720, 0.8925, 0.7939, 0.9996),
    "pallet_box": (0.6985, 0.6262, 0.4882, 0.8848),
    "table": (0.9282, 0.9021, 0.8435, 1.0000),
    "trash_can": (0.9677, 0.8937, 0.8854, 0.9974),
    "cart": (0.7315, 0.8799, 0.6496, 0.9451),
    "pallet_jack": (0.7054, 0.6988, 0.5129, 1.0000),
    "youbot": (0.7475, 0.7791, 0.6024, 0.9212),
    "rbkairos": (0.4439, 0.8760, 0.3977, 0.9811),
    "p3dx": (0.7943, 0.8711, 0.7042, 0.9607),
    "robotino": (0.8388, 0.7634, 0.6583, 0.9484),
    "p3at": (0.8588, 0.8045, 0.7137, 0.9301),
    "lift": (0.9454, 0.9188, 0.8720, 0.8505),
    "total_without_background": (0.8024, 0.8206, 0.6879, 0.9470),
}
"""The paper's Table 1 (synthetic test set) as fractions: per class (precision, recall,
IoU, AP@0.5); the last row's AP is the paper-protocol mAP@0.5."""

PAPER_MAP: dict[str, float] = {"map@0.5": 0.9470, "map@0.1:0.9": 0.7681, "map@0.5:0.95": 0.5708}
"""The paper's mAPs on its synthetic test set (its own protocol), fractions."""

PAPER_TABLE3: dict[str, tuple[float, float, float, float, float, float] | None] = {
    # class: (precision %, recall %, IoU %, x error m, y error m, yaw error rad)
    "person": (63.92, 67.86, 49.19, 0.0695, 0.0152, 0.08),
    "trash_bin": (71.84, 79.31, 62.63, 0.0082, 0.0139, 2.90),
    "chair": (85.84, 78.14, 69.52, 0.0149, 0.0072, 0.08),
    "pallet_box": (95.05, 88.21, 84.38, 0.0089, 0.0134, 0.02),
    "table": (87.20, 84.17, 74.82, 0.0246, 0.0316, 0.56),
    "trash_can": (94.38, 91.88, 87.32, 0.0169, 0.0135, 1.55),
    "cart": (91.97, 92.22, 85.51, 0.0101, 0.0254, 0.04),
    "pallet_jack": (81.56, 54.17, 48.32, 0.0707, 0.0332, 0.07),
    "youbot": (68.45, 60.52, 48.17, 0.0500, 0.0537, 0.05),
    "rbkairos": None,  # used as detection robot, not evaluated
    "p3dx": (89.97, 76.68, 71.48, 0.0214, 0.0894, 0.49),
    "robotino": (85.77, 78.27, 70.72, 0.0188, 0.0146, 0.18),
    "p3at": (87.95, 79.38, 71.96, 0.0122, 0.0211, 0.09),
    "lift": (91.06, 75.41, 70.55, 0.0237, 0.0333, 0.38),
}
"""The paper's Table 3 (its CNN, scenarios 1 and 2 merged), per class; None: not scored."""

PAPER_TABLE3_TOTAL: tuple[float, float, float, float, float, float] = (
    84.55,
    78.71,
    70.22,
    0.0298,
    0.0274,
    0.135,
)
"""The paper's Total row of Table 3 (yaw total with symmetric classes modulo pi)."""

PAPER_TABLE4: dict[str, float] = {
    "pointcloud2_to_array": 0.1485,
    "filtering": 0.0009,
    "bev": 0.0090,
    "prediction": 0.0406,
    "aggregation": 0.0015,
}
"""The paper's Table 4, seconds per scan (aggregation: per map-builder cycle)."""

TABLE4_STAGES: dict[str, str] = {
    "pointcloud2_to_array": "PointCloud2 msg -> array",
    "filtering": "Points filtering",
    "bev": "BEV building",
    "prediction": "Prediction (network + decoding)",
    "aggregation": "Data aggregation (map builder cycle)",
}
"""Table 4's stage keys and the paper's row names."""

PAPER_HEADLINE: dict[str, float] = {
    "map@0.5": PAPER_TABLE1["total_without_background"][3] or 0.0,
    "miou": PAPER_TABLE1["total_without_background"][2],
    "map_iou": PAPER_TABLE3_TOTAL[2] / 100,
    "x_err": PAPER_TABLE3_TOTAL[3],
    "y_err": PAPER_TABLE3_TOTAL[4],
    "yaw_err": PAPER_TABLE3_TOTAL[5],
    "prediction_s": PAPER_TABLE4["prediction"],
}
"""The paper's headline figures (fractions, m, rad, s) for summary cards and the README."""
