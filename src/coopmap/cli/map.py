"""``coopmap map``: run a multi-robot scenario through a detection source and the map
builder, and write the fused maps, the tracks and the paper's Table 3."""

from __future__ import annotations

from pathlib import Path

import typer

__all__ = ["register"]

DETECTORS = ("oracle", "cnn")


def register(app: typer.Typer) -> None:
    @app.command("map")
    def map_command(
        scenario: str = typer.Option(
            "paper1",
            "--scenario",
            "-s",
            help="paper1, paper2, reid, or a scenario YAML file; a comma list runs each "
            "into OUT/<name>/ and writes one merged Table 3 (paper1,paper2 = the paper's).",
        ),
        detector: str = typer.Option(
            "oracle",
            "--detector",
            "-d",
            help="Detection source: oracle (ground truth + noise) or cnn.",
        ),
        out: Path = typer.Option(..., "--out", "-o", help="Output folder."),
        duration: float | None = typer.Option(
            None, "--duration", help="Simulated seconds (default: the scenario's)."
        ),
        seed: int | None = typer.Option(
            None, "--seed", help="World and oracle seed (default: the scenario's)."
        ),
        gif: bool = typer.Option(
            True, "--gif/--no-gif", help="Write run.gif (the fused map with ids over time)."
        ),
        weights: Path | None = typer.Option(
            None,
            "--weights",
            help="cnn: checkpoint or ONNX file (default: models/coopmap_fast.pt).",
        ),
        backend: str = typer.Option("torch", "--backend", help="cnn: torch or onnx."),
        device: str = typer.Option("cpu", "--device", help="cnn: torch device, e.g. cpu or cuda."),
        oracle_config: str = typer.Option(
            "default", "--oracle-config", help="oracle: preset name (configs/oracle) or YAML file."
        ),
        mapping_config: str = typer.Option(
            "default", "--mapping-config", help="Map builder preset (configs/mapping) or YAML file."
        ),
        threads: int = typer.Option(2, "--threads", help="CPU threads for torch / the network."),
        foxglove: bool = typer.Option(
            False,
            "--foxglove",
            help="Serve a live Foxglove view while it runs: map, clouds, boxes, tracks "
            "(Foxglove: Open connection -> ws://127.0.0.1:PORT; needs foxglove-sdk).",
        ),
        foxglove_port: int = typer.Option(
            8765, "--foxglove-port", min=0, max=65535, help="Port of the Foxglove server."
        ),
    ) -> None:
        """Simulate a scenario, detect in every robot's scans, fuse them into one map, score it.

        Writes OUT/metrics.json, OUT/report.md and OUT/report.html (the maps and the
        paper's Table 3 with its figures beside ours), OUT/map_instance.png,
        OUT/map_semantic.png (and _gt), OUT/map_occupancy.png, OUT/tracks.csv,
        OUT/errors.csv/.png (errors over time), OUT/static_map.yaml/.pgm and OUT/run.gif.

        Examples:

            coopmap map --scenario paper1 --detector oracle --out out/paper1

            coopmap map --scenario reid --duration 12 --no-gif --out out/reid

            coopmap map --scenario paper1,paper2 --out out/table3

            coopmap map --scenario paper1 --foxglove --out out/live   # watch in Foxglove

            coopmap map --scenario my_hall.yaml --detector cnn --weights models/coopmap_fast.pt --out out/cnn
        """
        import os

        # One OpenBLAS thread: the ray caster's threads and a multi-threaded BLAS fight
        # over the cores (a rotated scan takes 2-3x longer); set before numpy loads.
        os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
        from coopmap.errors import ScenarioError

        if detector not in DETECTORS:
            raise ScenarioError(
                f"unknown detector {detector!r}; expected one of {', '.join(DETECTORS)}"
            )
        if duration is not None and not duration > 0:  # also NaN
            raise ScenarioError(f"--duration must be > 0 s, got {duration}")
        if threads < 1:
            raise ScenarioError(f"--threads must be >= 1, got {threads}")

        import json

        import torch
        from rich.console import Console

        from coopmap.mapping import load_mapping_config
        from coopmap.report import scenario_report
        from coopmap.scenario import (
            load_oracle_config,
            load_scenario,
            make_source,
            run_scenario,
            summary_table,
            write_report,
        )
        from coopmap.scenario.report import merge_metrics
        from coopmap.scenario.run import jsonable

        torch.set_num_threads(threads)
        console = Console(width=max(Console().width, 120))
        mcfg = load_mapping_config(mapping_config)
        if detector == "oracle":
            ocfg = load_oracle_config(oracle_config)
            if seed is not None:
                ocfg = ocfg.model_copy(update={"seed": seed})
            source = make_source("oracle", config=ocfg)
        else:
            source = make_source(
                "cnn", weights=weights, backend=backend, device=device, threads=threads
            )
        names = [n.strip() for n in scenario.split(",") if n.strip()]
        runs = []
        view = None
        if foxglove:
            from coopmap.ros.foxglove import FoxgloveSource, FoxgloveView

            view = FoxgloveView(port=foxglove_port)
            console.print(f"Foxglove: open connection [bold]{view.url}[/]", highlight=False)
        try:
            for name in names:
                world = load_scenario(name, seed=seed, duration=duration)
                run_out = out if len(names) == 1 else out / world.config.name
                src = source if view is None else FoxgloveSource(source, world, view, mcfg)
                result = run_scenario(world, src, run_out, mapping_config=mcfg, gif=gif)
                runs.append(result.metrics)
                page = scenario_report(result.metrics).to_html(run_out)  # report.md's twin
                (run_out / "report.html").write_text(page)
                console.print(
                    f"outputs in [bold]{run_out}[/]: " + ", ".join(sorted(result.files)),
                    highlight=False,
                )
        finally:
            if view is not None:
                view.close()
        metrics = runs[0]
        if len(runs) > 1:  # one Table 3 over all the runs, as the paper's
            metrics = merge_metrics(runs)
            (out / "metrics.json").write_text(json.dumps(jsonable(metrics), indent=2))
            (out / "report.md").write_text(write_report(metrics))
            console.print(f"merged Table 3 in [bold]{out / 'report.md'}[/]", highlight=False)
        console.print(summary_table(metrics))
        for goal, g in metrics["goals"].items():
            mark = "[green]met[/]" if g["met"] else "[red]not met[/]"
            console.print(f"  {goal}: {g['value']:.4g} {mark}", highlight=False)
