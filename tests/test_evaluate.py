"""End-to-end evaluation: a tiny dataset on disk, an oracle detector and a random model."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest

from coopmap.bev.geometry import BEVGeometry
from coopmap.boxes import Boxes
from coopmap.classes import CLASS_NAMES, CLASSES
from coopmap.dataset import DatasetSplit, Sample, write_sample
from coopmap.evaluate import PAPER_TABLE1, evaluate_split
from coopmap.metrics import reduce_majority

GEO = BEVGeometry()


def _seg_from_boxes(boxes: Boxes, geometry: BEVGeometry) -> np.ndarray:
    """(H, W) uint8 class + 1 map of the boxes' footprints (cell centres inside)."""
    x, y = geometry.cell_centres()
    xx, yy = np.meshgrid(x, y, indexing="ij")
    pts = np.stack([xx.ravel(), yy.ravel(), np.zeros(xx.size)], axis=1)
    seg = np.zeros(geometry.shape, np.uint8)
    flat = seg.reshape(-1)
    for k, inside in enumerate(
        boxes.with_(
            params=np.c_[
                boxes.params[:, :2],
                np.zeros(len(boxes)),
                boxes.params[:, 3:5],
                np.full(len(boxes), 10.0),
                boxes.yaw,
            ]
        ).contains_points(pts)
    ):
        flat[inside] = boxes.cls[k] + 1
    return seg


def _points_for(boxes: Boxes, rng: np.random.Generator) -> np.ndarray:
    """Floor points plus a block of points in every box (sensor frame, floor at -0.5 m)."""
    floor = np.c_[
        rng.uniform(0, 10, 3000), rng.uniform(-5, 5, 3000), np.full(3000, -0.5), np.zeros(3000)
    ]
    parts = [floor]
    for p in boxes.params:
        n = 400
        u, v = rng.uniform(-0.5, 0.5, (2, n))
        c, s = np.cos(p[6]), np.sin(p[6])
        x = p[0] + c * u * p[4] - s * v * p[3]
        y = p[1] + s * u * p[4] + c * v * p[3]
        z = rng.uniform(p[2] - p[5] / 2, p[2] + p[5] / 2, n)
        parts.append(np.c_[x, y, z, np.zeros(n)])
    return np.concatenate(parts).astype(np.float32)


@pytest.fixture(scope="module")
def tiny_split(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("data") / "test"
    rng = np.random.default_rng(5)
    specs = [
        [(0, 2.0, 1.0, 0.3), (3, 5.0, -2.0, 1.0), (10, 7.0, 2.5, -2.0)],
        [(4, 3.0, 0.0, 0.5), (0, 6.0, -3.0, 2.0), (6, 8.5, 3.5, 0.0)],
        [(13, 4.0, 2.0, 1.5), (9, 2.5, -2.5, -0.7), (0, 11.0, 0.0, 0.0)],  # last: centre outside
    ]
    for i, spec in enumerate(specs):
        rows = []
        for cls, x, y, yaw in spec:
            w, length, h = CLASSES[cls].dims
            rows.append([cls, x, y, -0.5 + h / 2, w, length, h, yaw])
        boxes = Boxes.from_rows(rows)
        write_sample(
            root,
            f"{i:06d}",
            Sample(f"{i:06d}", _points_for(boxes, rng), boxes, _seg_from_boxes(boxes, GEO)),
        )
    (root / "meta.json").write_text(json.dumps({"geometry": GEO.model_dump()}))
    return root


@dataclass
class _Detection:
    boxes: Boxes
    class_map: np.ndarray
    output_geometry: BEVGeometry
    timings: dict[str, float] = field(default_factory=dict)


class _Oracle:
    """Returns the labels of the sample whose points it is given (a perfect detector)."""

    def __init__(self, split: DatasetSplit) -> None:
        self.by_key = {s.points.tobytes(): s for s in split}
        self.out = GEO.downsampled(4)

    def __call__(self, points: np.ndarray) -> _Detection:
        s = self.by_key[points.tobytes()]
        inside = s.boxes.x < 10.0
        boxes = s.boxes[inside].with_(score=np.full(int(inside.sum()), 0.9, np.float32))
        return _Detection(boxes, reduce_majority(s.seg, self.out.shape), self.out, {"net": 0.001})


def test_oracle_scores_one_and_writes_detections(tiny_split: Path, tmp_path: Path) -> None:
    split = DatasetSplit(tiny_split)
    res = evaluate_split(split, _Oracle(split), detections_dir=tmp_path / "det", progress=False)
    assert res.n_samples == 3 and res.n_gt_outside == 1
    for proto in ("paper", "standard"):
        assert res.detection.summary(proto) == {
            "map@0.5": 1.0,
            "map@0.1:0.9": 1.0,
            "map@0.5:0.95": 1.0,
        }
    assert res.segmentation.miou_without_background == pytest.approx(1.0)
    assert res.segmentation.grid == (152, 152)
    lines = (tmp_path / "det" / "000000.txt").read_text().splitlines()
    assert len(lines) == 3 and len(lines[0].split()) == 9
    back = Boxes.from_rows([[float(v) for v in ln.split()] for ln in lines], with_score=True)
    np.testing.assert_allclose(back.params, split[0].boxes.params, atol=1e-6)
    assert res.timings["net"] == pytest.approx(1.0) and "total" in res.timings


def test_metrics_json_schema_and_report(tiny_split: Path, tmp_path: Path) -> None:
    split = DatasetSplit(tiny_split)
    res = evaluate_split(split, _Oracle(split), max_samples=2, progress=False)
    res.write(tmp_path)
    m = json.loads((tmp_path / "metrics.json").read_text())
    for proto in ("standard", "paper"):
        d = m["detection"][proto]
        assert set(d["ap@0.5"]) == set(CLASS_NAMES)
        for key in ("map@0.5", "map@0.1:0.9", "map@0.5:0.95"):
            assert 0.0 <= d[key] <= 1.0
        assert all(v is None or 0.0 <= v <= 1.0 for v in d["ap@0.5"].values())
    seg = m["segmentation"]
    assert set(seg["per_class"]) == set(CLASS_NAMES)
    for entry in seg["per_class"].values():
        assert {"precision", "recall", "iou"} <= set(entry)
    assert 0.0 <= seg["miou_without_background"] <= 1.0

    def leaves(d: object) -> list[object]:
        if isinstance(d, dict):
            return [v for x in d.values() for v in leaves(x)]
        return [d]

    # the two score trees hold fractions only (None where undefined)
    for v in leaves(m["detection"]) + leaves(m["segmentation"]):
        assert v is None or (isinstance(v, float) and 0.0 <= v <= 1.0), v
    assert m["segmentation_counts"]["grid"] == [152, 152]
    assert m["detection_counts"]["counts"]["person"]["gt"] >= 1
    assert m["samples"] == 2
    report = (tmp_path / "report.md").read_text()
    assert "| 0: Person |" in report and "Total w/o background" in report  # label-file ids
    assert f"{100 * PAPER_TABLE1['chair'][3]:.2f}" in report  # the paper's figure beside ours


@pytest.fixture(scope="module")
def small_model():  # type: ignore[no-untyped-def]
    import torch

    from coopmap.model import build_model

    torch.manual_seed(0)
    torch.set_num_threads(2)
    return build_model("fast", geometry=BEVGeometry(rows=128, cols=128)).eval()


def test_random_model_end_to_end(tiny_split: Path, tmp_path: Path, small_model) -> None:  # type: ignore[no-untyped-def]
    from coopmap.detect import Detector

    detector = Detector.from_model(small_model, score_threshold=0.05)
    res = evaluate_split(
        DatasetSplit(tiny_split), detector, detections_dir=tmp_path / "detections", progress=False
    )
    res.write(tmp_path)
    assert res.segmentation.grid == (32, 32)
    assert sorted(p.name for p in (tmp_path / "detections").iterdir()) == [
        "000000.txt",
        "000001.txt",
        "000002.txt",
    ]
    m = json.loads((tmp_path / "metrics.json").read_text())
    assert m["segmentation_counts"]["grid"] == [32, 32]
    assert {"bev", "network", "decode", "total"} <= set(m["timings_ms"])
    for proto in ("standard", "paper"):
        assert 0.0 <= m["detection"][proto]["map@0.5"] <= 1.0
    assert (tmp_path / "report.md").is_file()


def test_cli_evaluate_writes_all_files(tiny_split: Path, tmp_path: Path, small_model) -> None:  # type: ignore[no-untyped-def]
    from typer.testing import CliRunner

    from coopmap.cli import app
    from coopmap.model import save_checkpoint

    weights = tmp_path / "w.pt"
    save_checkpoint(weights, small_model)
    out = tmp_path / "eval"
    args = [
        "evaluate",
        "--data",
        str(tiny_split),
        "--weights",
        str(weights),
        "--out",
        str(out),
        "--max-samples",
        "2",
    ]
    res = CliRunner().invoke(app, args)
    assert res.exit_code == 0, res.output
    assert (out / "metrics.json").is_file() and (out / "report.md").is_file()
    assert len(list((out / "detections").glob("*.txt"))) == 2
    assert "mAP@0.5" in res.output


def test_cli_evaluate_missing_weights(tiny_split: Path, tmp_path: Path) -> None:
    from coopmap.cli.evaluate import evaluate
    from coopmap.errors import ModelError

    with pytest.raises(ModelError, match=r"nope\.pt does not exist"):
        evaluate(
            data=tiny_split,
            out=tmp_path,
            weights=tmp_path / "nope.pt",
            max_samples=None,
            score_threshold=0.3,
            device="cpu",
            all_gt=False,
        )


def test_cli_detect_on_npy_and_pcd(tiny_split: Path, tmp_path: Path, small_model) -> None:  # type: ignore[no-untyped-def]
    from PIL import Image
    from typer.testing import CliRunner

    from coopmap.cli import app
    from coopmap.io import write_points
    from coopmap.model import save_checkpoint

    weights = tmp_path / "w.pt"
    save_checkpoint(weights, small_model)
    scans = tmp_path / "scans"
    scans.mkdir()
    pts = DatasetSplit(tiny_split)[0].points
    write_points(scans / "sim.npy", pts)
    write_points(scans / "real.pcd", pts + np.array([0, 0, -0.8, 0], np.float32))  # floor lower
    (scans / "notes.txt").write_text("not a scan")
    out = tmp_path / "out"
    res = CliRunner().invoke(
        app,
        [
            "detect",
            str(scans),
            "--out",
            str(out),
            "--weights",
            str(weights),
            "--score-threshold",
            "0.01",
        ],
    )
    assert res.exit_code == 0, res.output
    for stem in ("sim", "real"):
        lines = (out / f"{stem}.txt").read_text().splitlines()
        assert all(len(ln.split()) == 9 for ln in lines)
        with Image.open(out / f"{stem}.png") as im:
            assert im.mode == "RGB" and im.width > im.height > 128
    table = res.output[res.output.index("coopmap detect") :]
    assert "real" in table and "fit" in table  # ground=auto: the floor fitted per scan


def test_detect_sources_and_errors(tmp_path: Path) -> None:
    from coopmap.cli.detect import scan_files
    from coopmap.errors import PointCloudError

    with pytest.raises(PointCloudError, match="does not exist"):
        scan_files(tmp_path / "missing.pcd")
    with pytest.raises(PointCloudError, match="holds no"):
        scan_files(tmp_path)
    (tmp_path / "lidar").mkdir()
    (tmp_path / "lidar" / "000001.bin").write_bytes(np.zeros((2, 4), np.float32).tobytes())
    (tmp_path / "lidar" / "000000.bin").write_bytes(np.zeros((2, 4), np.float32).tobytes())
    assert [p.name for p in scan_files(tmp_path)] == [
        "000000.bin",
        "000001.bin",
    ]  # a split's lidar/
    (tmp_path / "x.las").write_text("")
    with pytest.raises(PointCloudError, match=r"unknown point-cloud format '\.las'"):
        scan_files(tmp_path / "x.las")


class _TargetDetector:
    """Encodes each sample's labels as network targets and decodes them like outputs."""

    def __init__(self, split: DatasetSplit, input_geometry: BEVGeometry) -> None:
        self.by_key = {s.points.tobytes(): s for s in split}
        self.split_geometry = split.geometry
        self.geometry = input_geometry
        self.out = input_geometry.downsampled(4)

    def __call__(self, points: np.ndarray) -> _Detection:
        import torch

        from coopmap.model import decode, encode_targets

        s = self.by_key[points.tobytes()]
        t = encode_targets(s.boxes, s.seg, self.geometry, seg_geometry=self.split_geometry)
        h, w = self.out.shape
        used = t["obj_mask"] > 0
        dense = {}
        for name in ("cen_offset", "direction", "z_coor", "dim"):
            grid = np.zeros((t[name].shape[1], h * w), np.float32)
            grid[:, t["indices"][used]] = t[name][used].T
            dense[name] = torch.from_numpy(grid.reshape(1, -1, h, w))
        hm = np.clip(t["hm_cen"], 1e-4, 1 - 1e-4)
        dense["hm_cen"] = torch.from_numpy(np.log(hm / (1 - hm))[None])
        seg = np.where(t["seg"] == 255, 0, t["seg"])
        dense["seg"] = (
            torch.nn.functional.one_hot(torch.from_numpy(seg), 15).permute(2, 0, 1)[None].float()
        )
        boxes, class_map = decode(dense, self.out, score_threshold=0.3)[0]
        return _Detection(boxes, class_map, self.out)


@pytest.mark.parametrize("rows", [608, 320])
def test_targets_decoded_as_outputs_score_one(tiny_split: Path, rows: int) -> None:
    """Target encoder -> decoder -> metrics agree on frames, dims and yaw (AP@0.5 = 1)."""
    split = DatasetSplit(tiny_split)
    det = _TargetDetector(split, GEO.scaled(rows))
    res = evaluate_split(split, det, progress=False)
    for proto in ("paper", "standard"):
        assert res.detection.map(proto, (0.5,)) == 1.0
    assert np.nanmax(res.detection.yaw_error) < 1e-3
    assert res.segmentation.miou_without_background == 1.0
