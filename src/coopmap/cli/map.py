"""``coopmap map``: run a multi-robot scenario through a detection source and the map
builder, and write the fused maps, the tracks and the paper's Table 3."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer

if TYPE_CHECKING:
    from rich.console import Console

    from coopmap.mapping import MappingConfig
    from coopmap.scenario import DetectionSource, RunObserver

__all__ = ["register"]

DETECTORS = ("oracle", "cnn", "replay")

# the options, declared once (typer reads them from the annotations)
Scenario = Annotated[
    str,
    typer.Option(
        "--scenario",
        "-s",
        help="paper1, paper2, reid, hall_* (the shipped ones), random:SEED (a random hall "
        "drawn from SEED) or a scenario YAML file; a comma list runs each "
        "into OUT/<name>/ and writes one merged Table 3 (paper1,paper2 = the paper's).",
    ),
]
Detector = Annotated[
    str,
    typer.Option(
        "--detector",
        "-d",
        help="Detection source: oracle (ground truth + noise), cnn, or replay (the "
        "detections a run saved with --save-detections: see --replay).",
    ),
]
SaveDetections = Annotated[
    bool,
    typer.Option(
        "--save-detections",
        help="Also write OUT/detections.npz: every scan's boxes and class map, for "
        "--detector replay (map-builder settings compared on the same detections).",
    ),
]
Replay = Annotated[
    Path | None,
    typer.Option(
        "--replay",
        help="replay: a detections.npz, or the OUT folder of the run that saved it "
        "(with several scenarios: its OUT/<name>/detections.npz).",
    ),
]
Out = Annotated[Path, typer.Option("--out", "-o", help="Output folder.")]
Duration = Annotated[
    float | None, typer.Option("--duration", help="Simulated seconds (default: the scenario's).")
]
Seed = Annotated[
    int | None, typer.Option("--seed", help="World and oracle seed (default: the scenario's).")
]
PoseError = Annotated[
    bool | None,
    typer.Option(
        "--pose-error/--no-pose-error",
        help="Robots report their poses with an AMCL-like error (noise + slow drift) or "
        "exactly (default: the scenario's pose_error.enabled).",
    ),
]
Gif = Annotated[
    bool, typer.Option("--gif/--no-gif", help="Write run.gif (the fused map with ids over time).")
]
Weights = Annotated[
    Path | None,
    typer.Option(
        "--weights", help="cnn: checkpoint or ONNX file (default: models/coopmap_fast.pt)."
    ),
]
Backend = Annotated[str, typer.Option("--backend", help="cnn: torch or onnx.")]
Device = Annotated[str, typer.Option("--device", help="cnn: torch device, e.g. cpu or cuda.")]
OracleConfigOpt = Annotated[
    str,
    typer.Option("--oracle-config", help="oracle: preset name (configs/oracle) or YAML file."),
]
MappingConfigOpt = Annotated[
    str,
    typer.Option("--mapping-config", help="Map builder preset (configs/mapping) or YAML file."),
]
Threads = Annotated[int, typer.Option("--threads", help="CPU threads for torch / the network.")]
Foxglove = Annotated[
    bool,
    typer.Option(
        "--foxglove",
        help="Serve a live Foxglove view while it runs: map, clouds, boxes, tracks "
        "(Foxglove: Open connection -> ws://127.0.0.1:PORT; needs foxglove-sdk).",
    ),
]
FoxglovePort = Annotated[
    int,
    typer.Option("--foxglove-port", min=0, max=65535, help="Port of the Foxglove server."),
]


def map_command(
    *,
    scenario: Scenario = "paper1",
    detector: Detector = "oracle",
    out: Out,
    duration: Duration = None,
    seed: Seed = None,
    pose_error: PoseError = None,
    gif: Gif = True,
    weights: Weights = None,
    backend: Backend = "torch",
    device: Device = "cpu",
    oracle_config: OracleConfigOpt = "default",
    mapping_config: MappingConfigOpt = "default",
    threads: Threads = 2,
    foxglove: Foxglove = False,
    foxglove_port: FoxglovePort = 8765,
    save_detections: SaveDetections = False,
    replay: Replay = None,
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

        coopmap map --scenario hall_mix --detector cnn --pose-error --out out/amcl   # noisy robot poses

        coopmap map --scenario paper1 --foxglove --out out/live   # watch in Foxglove

        coopmap map --scenario my_hall.yaml --detector cnn --weights models/coopmap_fast.pt --out out/cnn

        coopmap map --scenario random:5,random:6,random:7 --detector cnn --out out/random   # random halls

        coopmap map --scenario hall_mix --detector cnn --save-detections --out out/cnn   # once

        coopmap map --scenario hall_mix --detector replay --replay out/cnn --mapping-config mine.yaml --out out/mine
    """
    import os

    # One OpenBLAS thread: the ray caster's threads and a multi-threaded BLAS fight
    # over the cores (a rotated scan takes 2-3x longer); set before numpy loads.
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    _check_arguments(detector, duration, threads, replay)
    import torch
    from rich.console import Console

    from coopmap.mapping import load_mapping_config

    torch.set_num_threads(threads)  # the entry point sets the process's threads
    console = Console(width=max(Console().width, 120))
    source = (
        None
        if detector == "replay"  # one per scenario (_run_one)
        else _make_source(detector, oracle_config, seed, weights, backend, device, threads)
    )
    names = [n.strip() for n in scenario.split(",") if n.strip()]
    mcfg = load_mapping_config(mapping_config)
    observers: list[RunObserver] = []
    if gif:
        from coopmap.scenario import GifSink

        observers.append(GifSink())
    view = _start_view(console, foxglove_port, observers) if foxglove else None
    try:
        runs = [
            _run_one(
                name,
                (seed, duration, pose_error),
                source,
                (replay, save_detections),
                out,
                len(names) > 1,
                mcfg,
                observers,
                console,
            )
            for name in names
        ]
    finally:
        if view is not None:
            view.close()
    _summarise(runs, out, console)


def _check_arguments(
    detector: str, duration: float | None, threads: int, replay: Path | None = None
) -> None:
    """Raise ScenarioError for an unknown detector, a duration <= 0 (or NaN), threads < 1,
    replay without --replay or --replay with another detector."""
    from coopmap.errors import ScenarioError

    if detector not in DETECTORS:
        raise ScenarioError(
            f"unknown detector {detector!r}; expected one of {', '.join(DETECTORS)}"
        )
    if detector == "replay" and replay is None:
        raise ScenarioError("--detector replay needs --replay FILE_OR_FOLDER")
    if replay is not None and detector != "replay":
        raise ScenarioError(f"--replay is for --detector replay, not {detector!r}")
    if duration is not None and not duration > 0:  # also NaN
        raise ScenarioError(f"--duration must be > 0 s, got {duration}")
    if threads < 1:
        raise ScenarioError(f"--threads must be >= 1, got {threads}")


def _make_source(
    detector: str,
    oracle_config: str,
    seed: int | None,
    weights: Path | None,
    backend: str,
    device: str,
    threads: int,
) -> DetectionSource:
    """The oracle (its noise preset, reseeded by ``--seed``) or the network."""
    from coopmap.scenario import load_oracle_config, make_source

    if detector == "oracle":
        ocfg = load_oracle_config(oracle_config)
        if seed is not None:
            ocfg = ocfg.model_copy(update={"seed": seed})
        return make_source("oracle", config=ocfg)
    return make_source("cnn", weights=weights, backend=backend, device=device, threads=threads)


def _start_view(console: Console, port: int, observers: list[RunObserver]) -> Any:
    """Start the Foxglove server; its sink joins ``observers``; returns the view."""
    from coopmap.ros.foxglove import FoxgloveSink, FoxgloveView

    view = FoxgloveView(port=port)
    observers.append(FoxgloveSink(view))
    console.print(f"Foxglove: open connection [bold]{view.url}[/]", highlight=False)
    return view


def _replay_file(replay: Path, name: str, several: bool) -> Path:
    """The recording of scenario ``name``: ``replay`` itself if a file, else
    ``replay/<name>/detections.npz`` (several scenarios) or ``replay/detections.npz``."""
    if replay.is_dir():
        nested = replay / name / "detections.npz"
        return nested if several or nested.is_file() else replay / "detections.npz"
    return replay


def _run_one(
    name: str,
    overrides: tuple[int | None, float | None, bool | None],
    source: DetectionSource | None,
    recording: tuple[Path | None, bool],
    out: Path,
    several: bool,
    mcfg: MappingConfig,
    observers: list[RunObserver],
    console: Console,
) -> dict[str, Any]:
    """One scenario into ``out`` (``out/<name>`` when ``several``): its metrics.

    ``overrides``: (seed, duration, pose_error), None keeps the scenario's;
    ``recording``: (the --replay path or None, --save-detections); ``source`` is None
    for a replay. Each run gets fresh observers of the same kinds (a GIF per run; one
    live view)."""
    from coopmap.report import scenario_report
    from coopmap.scenario import GifSink, load_scenario, run_scenario
    from coopmap.scenario.recording import DetectionRecorder, ReplaySource, scene_fingerprint

    seed, duration, pose_error = overrides
    replay, save = recording
    world = load_scenario(name, seed=seed, duration=duration, pose_error=pose_error)
    run_out = out / world.config.name if several else out
    scene = scene_fingerprint(world.config, world.seed)
    if replay is not None:
        path = _replay_file(replay, world.config.name, several)
        source = ReplaySource(path, scenario=world.config.name, seed=world.seed, scene=scene)
        console.print(
            f"replaying {len(source)} frames of [bold]{source.recorded_by}[/] from {path}",
            highlight=False,
        )
    assert source is not None
    if save:
        source = DetectionRecorder(source)
    fresh = [GifSink() if isinstance(o, GifSink) else o for o in observers]
    result = run_scenario(world, source, run_out, mapping_config=mcfg, observers=fresh)
    if isinstance(source, DetectionRecorder):
        saved = source.save(run_out / "detections.npz", world.config.name, world.seed, scene)
        result.files["detections"] = saved
    page = scenario_report(result.metrics).to_html(run_out)  # report.md's twin
    (run_out / "report.html").write_text(page)
    console.print(
        f"outputs in [bold]{run_out}[/]: " + ", ".join(sorted(result.files)), highlight=False
    )
    return result.metrics


def _summarise(runs: list[dict[str, Any]], out: Path, console: Console) -> None:
    """Merge several runs into one Table 3 (as the paper's); print the table and goals."""
    import json

    from coopmap.scenario import summary_table, write_report
    from coopmap.scenario.report import merge_metrics
    from coopmap.scenario.run import jsonable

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


def register(app: typer.Typer) -> None:
    """Add ``coopmap map`` to the command line."""
    app.command("map")(map_command)
