"""``coopmap demo``: the whole system on its embedded default (``make demo`` runs it)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from coopmap.errors import ConfigError, ModelError

__all__ = ["register"]

DEMO_OUT = Path("demo_out")


# the options, declared once (typer reads them from the annotations)
Out = Annotated[Path, typer.Option("--out", "--out-dir", help="Folder for the report.")]
Duration = Annotated[
    float | None,
    typer.Option(help="Simulated seconds of the scenario (default: the demo config's, 10)."),
]
Weights = Annotated[
    Path | None,
    typer.Option(help="Model checkpoint (.pt) or .onnx (default: models/coopmap_fast.pt)."),
]
Ros = Annotated[
    bool | None,
    typer.Option(
        "--ros/--no-ros",
        help="Take the ROS 2 nodes' message path and write the MCAP bag (default: when "
        "the ROS 2 wheels are installed; otherwise the core runs in-process).",
    ),
]
Samples = Annotated[
    int | None,
    typer.Option(help="Fresh synthetic test scans for Table 1 (default: the config's, 80)."),
]
Scenario = Annotated[str | None, typer.Option(help="Scenario name or YAML (default paper1).")]
Config = Annotated[
    Path | None, typer.Option(help="Demo config YAML (default configs/demo/default.yaml).")
]


def register(app: typer.Typer) -> None:
    """Add ``coopmap demo`` to the command line."""
    app.command("demo")(demo_command)


def demo_command(
    out: Out = DEMO_OUT,
    duration: Duration = None,
    weights: Weights = None,
    ros: Ros = None,
    samples: Samples = None,
    scenario: Scenario = None,
    config: Config = None,
) -> None:
    """Run the whole system on paper1 and write one report (HTML and Markdown).

    Simulated scans -> BEV -> CNN -> ROS 2 message path -> fused map -> evaluation;
    writes report.md / report.html, the maps, the instance table, the GIF and an
    MCAP bag of every topic into OUT (default demo_out/).

    Examples:

        coopmap demo

        coopmap demo --out /tmp/demo --duration 5 --samples 20 --no-ros

        coopmap demo --weights runs/ship/best.pt
    """
    if duration is not None and not duration > 0:  # also NaN
        raise ConfigError(f"--duration must be > 0 s, got {duration}")
    if samples is not None and samples < 1:
        raise ConfigError(f"--samples must be >= 1, got {samples}")
    if weights is not None and not weights.is_file():
        raise ModelError(f"--weights {weights} does not exist")
    if config is not None and not config.is_file():
        raise ConfigError(f"--config {config} does not exist")

    from rich.console import Console
    from rich.table import Table

    from coopmap.demo import load_demo_config, run_demo, summary_rows

    cfg = load_demo_config(config)
    update = {
        k: v
        for k, v in {"duration": duration, "samples": samples, "scenario": scenario}.items()
        if v is not None
    }
    cfg = cfg.model_validate({**cfg.model_dump(), **update})
    import torch

    torch.set_num_threads(cfg.threads)  # the entry point sets the process's threads
    console = Console()
    console.print(
        f"[bold]coopmap demo[/]: scenario {cfg.scenario}, {cfg.duration:g} s, "
        f"{cfg.samples} test scans -> {out}/"
    )
    result = run_demo(out, cfg, weights, ros, progress=True, say=console.print)
    table = Table(title="coopmap demo: ours beside the paper's")
    table.add_column("figure")
    table.add_column("ours", justify="right")
    table.add_column("paper", justify="right")
    for row in summary_rows(result):
        table.add_row(*row)
    console.print(table)
    for note in result.notes:
        console.print(f"[yellow]note:[/] {note}")
    console.print(f"report: [bold]{result.files['report.html']}[/] (and report.md)")
    if "demo_bag" in result.files:
        console.print(f"bag:    {result.files['demo_bag']} (MCAP; opens in Foxglove Studio)")
    console.print(f"files:  {out}/ ({len(result.files)} outputs)")
