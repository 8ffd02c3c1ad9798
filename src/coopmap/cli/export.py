"""``coopmap export``: a trained checkpoint -> ONNX, checked against PyTorch."""

from __future__ import annotations

from pathlib import Path

import typer

from coopmap.errors import ConfigError, ModelError

__all__ = ["export_checkpoint", "register"]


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


def register(app: typer.Typer) -> None:
    @app.command("export")
    def export_command(
        weights: Path = typer.Option(..., "--weights", "-w", help="coopmap checkpoint (.pt)."),
        out: Path = typer.Option(Path("model.onnx"), "--out", "-o", help="ONNX file to write."),
        opset: int = typer.Option(17, "--opset", help="ONNX opset (17 or newer)."),
        check: bool = typer.Option(
            True, "--check/--no-check", help="Compare ONNX and PyTorch outputs."
        ),
    ) -> None:
        """Export a trained network to ONNX for onnxruntime (or any ONNX runtime).

        The file holds the model config as metadata, so `coopmap detect --backend onnx`
        and the ROS detector node can use it alone.

        Examples:

            coopmap export --weights models/coopmap_fast.pt --out models/coopmap_fast.onnx

            coopmap export -w runs/paper/best.pt -o paper.onnx --opset 18
        """
        if not weights.is_file():
            raise ModelError(f"weights file {weights} does not exist")
        if out.suffix.lower() != ".onnx":
            raise ConfigError(f"--out must name a .onnx file, got {out}")
        if opset < 17:
            raise ConfigError(f"--opset must be 17 or newer, got {opset}")
        from rich.console import Console
        from rich.table import Table

        summary = export_checkpoint(weights, out, opset=opset, check=check)
        table = Table(title="coopmap export", show_header=False)
        for key, value in summary.items():
            table.add_row(key, str(value))
        Console().print(table)
