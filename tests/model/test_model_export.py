"""Checkpoints, ONNX export parity, and the per-scan Detector."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from coopmap.bev.geometry import BEVGeometry
from coopmap.detect import Detection, Detector
from coopmap.errors import ModelError
from coopmap.model import (
    OUTPUT_NAMES,
    OnnxModel,
    build_model,
    default_weights_path,
    export_onnx,
    load_checkpoint,
    save_checkpoint,
)

torch.set_num_threads(1)

GEO = BEVGeometry(rows=96, cols=96)


@pytest.fixture(scope="module")
def model() -> torch.nn.Module:
    torch.manual_seed(1)
    m = build_model("fast", geometry=GEO)
    # make BN statistics non-trivial so that parity is a real test
    with torch.no_grad():
        m.train()(torch.rand(2, 3, 96, 96))
    return m.eval()


def test_checkpoint_round_trip_fp32_and_fp16(model, tmp_path: Path) -> None:
    x = torch.rand(1, 3, 96, 96)
    with torch.no_grad():
        ref = model(x)
    save_checkpoint(
        tmp_path / "m.pt", model, epoch=7, metrics={"val_loss": 1.5}, dataset="synthetic"
    )
    loaded, meta = load_checkpoint(tmp_path / "m.pt")
    assert meta == {"epoch": 7, "metrics": {"val_loss": 1.5}, "dataset": "synthetic"}
    assert loaded.config == model.config and not loaded.training
    with torch.no_grad():
        got = loaded(x)
    assert all(torch.equal(ref[k], got[k]) for k in model.output_names)
    save_checkpoint(tmp_path / "h.pt", model, half=True)
    assert (tmp_path / "h.pt").stat().st_size < 0.6 * (tmp_path / "m.pt").stat().st_size
    half, _ = load_checkpoint(tmp_path / "h.pt")
    assert next(half.parameters()).dtype == torch.float32
    with torch.no_grad():
        assert (half(x)["seg"] - ref["seg"]).abs().max() < 5e-2
    same = build_model("fast", weights=tmp_path / "m.pt", geometry=GEO).eval()
    with torch.no_grad():
        assert torch.equal(same(x)["hm_cen"], ref["hm_cen"])
    save_checkpoint(tmp_path / "z.pt", model, half=True, compress=True, epoch=3)
    assert (tmp_path / "z.pt").read_bytes()[:2] == b"\x1f\x8b"  # gzip
    zipped, meta = load_checkpoint(tmp_path / "z.pt")
    assert meta == {"epoch": 3}
    with torch.no_grad():
        assert torch.equal(zipped(x)["seg"], half(x)["seg"])


def test_checkpoint_errors(tmp_path: Path) -> None:
    with pytest.raises(ModelError, match="does not exist"):
        load_checkpoint(tmp_path / "missing.pt")
    torch.save({"a": torch.zeros(1)}, tmp_path / "plain.pt")
    with pytest.raises(ModelError, match="not a coopmap checkpoint"):
        load_checkpoint(tmp_path / "plain.pt")
    (tmp_path / "junk.pt").write_bytes(b"not a torch file")
    with pytest.raises(ModelError, match="cannot read weights file"):
        load_checkpoint(tmp_path / "junk.pt")
    assert default_weights_path().parts[-3:] == ("coopmap", "models", "coopmap_fast.pt")


def test_onnx_parity(model, tmp_path: Path) -> None:
    path = export_onnx(model, tmp_path / "m.onnx", opset=17)
    import onnx

    proto = onnx.load(str(path))
    assert proto.opset_import[0].version >= 17
    om = OnnxModel(path, threads=1)
    assert om.config == model.config
    x = np.random.default_rng(0).random((2, 3, 96, 96), dtype=np.float32)
    with torch.no_grad():
        ref = model(torch.from_numpy(x))
    got = om(x)
    assert list(got) == list(model.output_names) == [*OUTPUT_NAMES, "axis"]
    for name in model.output_names:
        assert got[name].shape == tuple(ref[name].shape)
        assert np.abs(got[name] - ref[name].numpy()).max() < 1e-4, name
    det = Detector(path, score_threshold=0.0)  # an .onnx file runs on onnxruntime alone
    assert det.backend == "onnx" and det.geometry == GEO
    assert det(_scan()).class_map.shape == (24, 24)
    with pytest.raises(ModelError, match="takes 96x96 BEVs, got 64x64"):
        om(x[:, :, :64, :64])
    with pytest.raises(ModelError, match="opset must be >= 17"):
        export_onnx(model, tmp_path / "old.onnx", opset=13)


def test_onnx_parity_of_a_model_without_the_axis_output(tmp_path: Path) -> None:
    torch.manual_seed(2)
    m = build_model("fast", geometry=GEO, yaw_axis=False).eval()
    om = OnnxModel(export_onnx(m, tmp_path / "a.onnx"), threads=1)
    assert not om.config.yaw_axis
    x = np.random.default_rng(1).random((1, 3, 96, 96), dtype=np.float32)
    with torch.no_grad():
        ref = m(torch.from_numpy(x))
    got = om(x)
    assert list(got) == list(OUTPUT_NAMES)
    for name in got:
        assert np.abs(got[name] - ref[name].numpy()).max() < 1e-4, name
    a = Detector.from_model(m, backend="torch", score_threshold=0.0)(_scan(2))
    b = Detector(tmp_path / "a.onnx", score_threshold=0.0)(_scan(2))
    np.testing.assert_allclose(a.boxes.yaw[:10], b.boxes.yaw[:10], atol=1e-4)


def _scan(seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    floor = np.column_stack(
        [rng.uniform(0, 10, 5000), rng.uniform(-5, 5, 5000), np.full(5000, -0.5)]
    )
    box = np.column_stack(
        [rng.uniform(4, 4.5, 800), rng.uniform(0, 0.5, 800), rng.uniform(-0.5, 0.8, 800)]
    )
    pts = np.vstack([floor, box, [[np.nan, 0, 0], [50, 0, 0]]])
    return np.column_stack([pts, np.zeros(len(pts))]).astype(np.float32)


@pytest.mark.parametrize("backend", ["torch", "onnx"])
def test_detector_runs_on_a_scan(model, backend: str) -> None:
    det = Detector.from_model(model, backend=backend, score_threshold=0.0, threads=1)
    out = det(_scan())
    assert isinstance(out, Detection)
    assert out.bev.shape == (3, 96, 96) and out.bev.dtype == np.float32
    assert out.class_map.shape == (24, 24) and out.class_map.dtype == np.uint8
    assert out.output_geometry.shape == (24, 24)
    assert set(out.timings) == {"filter", "floor", "bev", "network", "decode"}
    assert len(out.boxes) == 50 and out.boxes.frame == "sensor"  # threshold 0: all top-K
    assert np.all(np.diff(out.boxes.score) <= 0)
    assert out.bev[2].max() > 0  # points reached the BEV


def test_detector_torch_and_onnx_agree(model) -> None:
    a = Detector.from_model(model, backend="torch", score_threshold=0.0)(_scan(1))
    b = Detector.from_model(model, backend="onnx", score_threshold=0.0)(_scan(1))
    np.testing.assert_array_equal(a.class_map, b.class_map)
    np.testing.assert_allclose(a.boxes.score[:10], b.boxes.score[:10], atol=1e-5)


@pytest.mark.parametrize("ground", ["lowest", "auto"])
def test_detector_levels_a_lower_sensor(model, ground: str) -> None:
    scan = _scan(2)
    raised = scan.copy()
    raised[:, 2] += 0.2  # the same scene seen by a sensor mounted 0.2 m lower
    a = Detector.from_model(model, score_threshold=0.0, ground=ground)(scan)
    b = Detector.from_model(model, score_threshold=0.0, ground=ground)(raised)
    np.testing.assert_allclose(a.bev, b.bev, atol=1e-6)
    # boxes are in the levelled frame (floor at -0.5 m): the same for both mounts
    np.testing.assert_allclose(b.boxes.z, a.boxes.z, atol=1e-5)
    assert (a.floor.height, b.floor.height) == pytest.approx((0.5, 0.3), abs=0.01)


def test_detector_errors(tmp_path: Path) -> None:
    with pytest.raises(ModelError, match="does not exist"):
        Detector(tmp_path / "none.pt")
    with pytest.raises(ModelError, match="backend must be"):
        Detector(tmp_path / "none.pt", backend="tensorrt")  # type: ignore[arg-type]


def test_cli_export(model, tmp_path: Path) -> None:
    from typer.testing import CliRunner

    from coopmap.cli import app

    save_checkpoint(tmp_path / "m.pt", model, epoch=3)
    runner = CliRunner()
    res = runner.invoke(
        app, ["export", "--weights", str(tmp_path / "m.pt"), "--out", str(tmp_path / "m.onnx")]
    )
    assert res.exit_code == 0, res.output
    assert "max |onnx - torch|" in res.output and (tmp_path / "m.onnx").is_file()
    assert OnnxModel(tmp_path / "m.onnx").config == model.config
    for spinning, entry in ((False, "0"), (True, "1")):  # off by default: 2 cores shared
        om = (
            OnnxModel(tmp_path / "m.onnx", spinning=spinning)
            if spinning
            else OnnxModel(tmp_path / "m.onnx")
        )
        opts = om.session.get_session_options()
        assert opts.get_session_config_entry("session.intra_op.allow_spinning") == entry
    res = runner.invoke(app, ["export", "--weights", str(tmp_path / "none.pt")])
    assert isinstance(res.exception, ModelError) and "does not exist" in str(res.exception)
    res = runner.invoke(
        app, ["export", "-w", str(tmp_path / "m.pt"), "-o", str(tmp_path / "m.txt")]
    )
    assert "must name a .onnx file" in str(res.exception)


def test_int8_export_keeps_config_heads_in_float_and_follows_the_float_model(
    model, tmp_path: Path
) -> None:
    import json

    import onnx
    from typer.testing import CliRunner

    from coopmap.cli import app
    from coopmap.model import quantize_onnx
    from coopmap.model.export import QUANT_KEY

    runner = CliRunner()
    data = tmp_path / "data"
    res = runner.invoke(
        app, ["generate", "--out", str(data), "--num", "3", "--seed", "5", "--split", "train"]
    )
    assert res.exit_code == 0, res.output
    save_checkpoint(tmp_path / "m.pt", model, epoch=1)
    args = ["export", "-w", str(tmp_path / "m.pt"), "-o", str(tmp_path / "m.onnx")]
    res = runner.invoke(app, [*args, "--int8", "--calibration", str(data / "train")])
    assert res.exit_code == 0, res.output
    assert "class map agreement" in res.output
    q_path = tmp_path / "m.int8.onnx"
    q = OnnxModel(q_path)
    assert q.config == model.config  # the grid travels with the int8 file too
    proto = onnx.load(str(q_path))
    meta = {p.key: p.value for p in proto.metadata_props}
    assert json.loads(meta[QUANT_KEY])["calibration_bevs"] == 3
    ops = [n.op_type for n in proto.graph.node]
    assert ops.count("QuantizeLinear") > 20
    producer = {t: n for n in proto.graph.node for t in n.output}
    tails = {producer[o.name].op_type for o in proto.graph.output}
    assert "Conv" in tails and not tails & {"DequantizeLinear", "QuantizeLinear"}
    assert q_path.stat().st_size < 0.5 * (tmp_path / "m.onnx").stat().st_size
    # on a calibration-like input the int8 heatmap stays near the float one
    from coopmap.cli.export import calibration_bevs

    bev = calibration_bevs(data / "train", GEO, 1)[0]
    a, b = OnnxModel(tmp_path / "m.onnx")(bev[None]), q(bev[None])
    sig = [1 / (1 + np.exp(-x["hm_cen"])) for x in (a, b)]
    assert float(np.abs(sig[0] - sig[1]).max()) < 0.2
    # errors name the value; nothing is written or lost on a failed quantisation
    res = runner.invoke(app, [*args, "--int8"])
    assert "--int8 needs --calibration" in str(res.exception)
    res = runner.invoke(app, [*args, "--int8", "--calibration", str(tmp_path / "nope")])
    assert "does not exist" in str(res.exception)
    res = runner.invoke(
        app, [*args, "--int8", "--calibration", str(data / "train"), "--calibration-scans", "0"]
    )
    assert "--calibration-scans must be >= 1, got 0" in str(res.exception)
    before = q_path.read_bytes()
    with pytest.raises(ModelError, match=r"calibration BEV 0 has shape \(3, 8, 8\)"):
        quantize_onnx(tmp_path / "m.onnx", q_path, [np.zeros((3, 8, 8), np.float32)])
    with pytest.raises(ModelError, match="no calibration BEVs"):
        quantize_onnx(tmp_path / "m.onnx", q_path, [])
    with pytest.raises(ModelError, match="would overwrite its source"):
        quantize_onnx(tmp_path / "m.onnx", tmp_path / "m.onnx", [bev])
    assert q_path.read_bytes() == before
