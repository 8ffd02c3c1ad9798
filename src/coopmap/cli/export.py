"""``coopmap export``: a trained checkpoint -> ONNX, checked against PyTorch."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import typer

from coopmap.errors import ConfigError, ModelError

if TYPE_CHECKING:
    import numpy as np

    from coopmap.bev.geometry import BEVGeometry

__all__ = ["calibration_bevs", "export_checkpoint", "quantize_export", "register"]


def export_checkpoint(
    weights: Path, out: Path, opset: int = 17, check: bool = True
) -> dict[str, object]:
    """Export ``weights`` to ``out``; with ``check``, compare both on a random BEV."""
    import numpy as np
    import torch

    from coopmap.model import OnnxModel, export_onnx, load_checkpoint

    model, meta = load_checkpoint(weights)
    export_onnx(model, out, opset=opset)
    rows, cols = model.config.geometry.shape
    summary: dict[str, object] = {
        "checkpoint": str(weights),
        "backbone": model.config.backbone,
        "input": f"1 x 3 x {rows} x {cols}",
        "parameters": f"{model.parameter_split()['total']:,}",
        "opset": opset,
        "written": f"{out} ({out.stat().st_size / 1e6:.1f} MB)",
    }
    if "epoch" in meta:
        summary["epoch"] = meta["epoch"]
    if check:
        x = np.random.default_rng(0).random((1, 3, rows, cols), dtype=np.float32)
        with torch.no_grad():
            ref = model(torch.from_numpy(x))
        got = OnnxModel(out)(x)
        diff = max(float(np.abs(got[k] - ref[k].numpy()).max()) for k in model.output_names)
        summary["max |onnx - torch|"] = f"{diff:.2e}"
        if diff >= 1e-4:
            raise ModelError(f"ONNX output differs from PyTorch by {diff:.2e} (>= 1e-4)")
    return summary


def calibration_bevs(split: Path, geometry: BEVGeometry, count: int) -> list[np.ndarray]:
    """``count`` BEVs (3, H, W) float32 of scans spread evenly over the dataset split
    ``split``, encoded as in training (levelled with the calibrated mount where the
    split has one, no augmentation) on ``geometry`` (a BEVGeometry)."""
    from coopmap.dataset import DatasetSplit
    from coopmap.train.data import BEVTrainingSet

    source = DatasetSplit(split)
    if count < 1:
        raise ConfigError(f"--calibration-scans must be >= 1, got {count}")
    n = min(count, len(source))
    if n == 0:
        raise ConfigError(f"--calibration split {split} holds no samples")
    picks = sorted({round(i * (len(source) - 1) / max(n - 1, 1)) for i in range(n)})
    items = BEVTrainingSet(source, geometry, augment=None, indices=picks)
    return [items[i]["bev"].numpy() for i in range(len(items))]


def quantize_export(
    onnx_path: Path, out: Path, split: Path, count: int, check: bool = True
) -> dict[str, object]:
    """Quantise the exported ``onnx_path`` to int8 at ``out`` with ``count`` calibration
    scans of ``split``; with ``check``, how far its outputs are from the float model's
    on those scans (heatmap peaks and the class map)."""
    import numpy as np

    from coopmap.model import OnnxModel, quantize_onnx

    fp32 = OnnxModel(onnx_path, threads=1)
    if fp32.config is None:
        raise ModelError(f"{onnx_path} carries no coopmap model config")
    bevs = calibration_bevs(split, fp32.config.geometry, count)
    quantize_onnx(onnx_path, out, bevs)
    summary: dict[str, object] = {
        "int8": f"{out} ({out.stat().st_size / 1e6:.1f} MB, {len(bevs)} calibration scans)"
    }
    if check:
        q = OnnxModel(out, threads=1)
        heat, agree = [], []
        for bev in bevs[:8]:
            a, b = fp32(bev[None]), q(bev[None])
            sig = [1 / (1 + np.exp(-x["hm_cen"])) for x in (a, b)]
            heat.append(float(np.abs(sig[0] - sig[1]).max()))
            agree.append(float((a["seg"].argmax(1) == b["seg"].argmax(1)).mean()))
        summary["max |int8 - float| heatmap"] = f"{max(heat):.3f}"
        summary["class map agreement"] = f"{100 * np.mean(agree):.1f} %"
    return summary


def register(app: typer.Typer) -> None:
    @app.command("export")
    def export_command(
        weights: Path = typer.Option(..., "--weights", "-w", help="coopmap checkpoint (.pt)."),
        out: Path = typer.Option(Path("model.onnx"), "--out", "-o", help="ONNX file to write."),
        opset: int = typer.Option(17, "--opset", help="ONNX opset (17 or newer)."),
        check: bool = typer.Option(
            True, "--check/--no-check", help="Compare ONNX and PyTorch outputs."
        ),
        int8: bool = typer.Option(
            False,
            "--int8",
            help="Also write an int8 model (OUT with .int8.onnx) for a faster CPU step.",
        ),
        calibration: Path | None = typer.Option(
            None, "--calibration", help="Dataset split whose scans calibrate --int8."
        ),
        calibration_scans: int = typer.Option(
            50, "--calibration-scans", help="Scans of --calibration to use (spread evenly)."
        ),
    ) -> None:
        """Export a trained network to ONNX for onnxruntime (or any ONNX runtime).

        The file holds the model config as metadata, so `coopmap detect --backend onnx`
        and the ROS detector node can use it alone.

        Examples:

            coopmap export --weights models/coopmap_fast.pt --out models/coopmap_fast.onnx

            coopmap export -w runs/paper/best.pt -o paper.onnx --opset 18

            coopmap export -w models/coopmap_fast.pt -o fast.onnx --int8 --calibration data/rand/val

        --int8 quantises the network statically (onnxruntime QDQ: int8 weights per
        channel, uint8 activations calibrated on the scans, the heads' last layers in
        float); measure its accuracy with `coopmap evaluate --weights OUT.int8.onnx`.
        """
        if not weights.is_file():
            raise ModelError(f"weights file {weights} does not exist")
        if out.suffix.lower() != ".onnx":
            raise ConfigError(f"--out must name a .onnx file, got {out}")
        if opset < 17:
            raise ConfigError(f"--opset must be 17 or newer, got {opset}")
        if int8 and calibration is None:
            raise ConfigError("--int8 needs --calibration DIR (a dataset split)")
        if calibration is not None and not int8:
            raise ConfigError("--calibration is only used with --int8")
        if calibration_scans < 1:
            raise ConfigError(f"--calibration-scans must be >= 1, got {calibration_scans}")
        if calibration is not None and not calibration.is_dir():
            raise ConfigError(f"--calibration split {calibration} does not exist")
        from rich.console import Console
        from rich.table import Table

        summary = export_checkpoint(weights, out, opset=opset, check=check)
        if int8:
            assert calibration is not None
            q_out = out.with_name(out.stem + ".int8.onnx")
            summary.update(quantize_export(out, q_out, calibration, calibration_scans, check))
        table = Table(title="coopmap export", show_header=False)
        for key, value in summary.items():
            table.add_row(key, str(value))
        Console().print(table)
