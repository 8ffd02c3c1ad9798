"""``coopmap ros``: run the ROS 2 nodes (all at once with ``launch``, or one each)."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Annotated, Any

import typer

from coopmap.errors import CoopmapError

ros_app = typer.Typer(
    name="ros",
    help="Run coopmap's ROS 2 nodes: the scenario player, per-robot detectors, the map builder.",
    no_args_is_help=True,
)


def _need_ros() -> None:
    from coopmap.ros import ros_available

    if not ros_available():
        raise CoopmapError(
            "the ROS 2 wheels (rclpy, message packages) are not installed: pip install -e '.[ros]'"
        )


def _run_node(module: str, namespace: str = "", **params: object) -> None:
    """Run the node of ``coopmap.ros.<module>`` (its ``main``) with ``params`` as ROS
    parameters in ``namespace``, until it ends or Ctrl-C."""
    import importlib

    from coopmap.ros.launch import ros_arguments

    _need_ros()
    main = importlib.import_module(f"coopmap.ros.{module}").main
    main(["coopmap", *ros_arguments(params, namespace)])


# the options of `ros launch`, declared once (typer reads them from the annotations)
LaunchScenario = Annotated[str, typer.Option(help="Scenario name, YAML file, or a .npz tick file.")]
LaunchDuration = Annotated[
    float,
    typer.Option(help="Stop after this many seconds of wall time (0: when the scenario ends)."),
]
LaunchDetector = Annotated[
    str, typer.Option(help="oracle: the player's ground truth, forwarded; cnn: the network.")
]
LaunchWeights = Annotated[
    str, typer.Option(help="Checkpoint for --detector cnn ('' = the shipped model).")
]
LaunchBackend = Annotated[
    str,
    typer.Option(help="Network runtime for --detector cnn: torch, or onnx (onnxruntime)."),
]
Rate = Annotated[float, typer.Option(help="Playback speed factor of the scenario.")]
StaticMap = Annotated[
    str, typer.Option(help="map_server yaml of the static map ('' = an empty hall).")
]
LogDir = Annotated[
    Path | None, typer.Option(help="Write each process's output to LOG_DIR/<name>.log.")
]
DomainId = Annotated[int | None, typer.Option(help="ROS_DOMAIN_ID for every process.")]
Foxglove = Annotated[
    bool,
    typer.Option(
        "--foxglove",
        help="Also serve a live Foxglove view of the topics (map, clouds, boxes, tracks) at "
        "ws://127.0.0.1:PORT; no ROS tools needed on the viewing side.",
    ),
]
FoxglovePort = Annotated[int, typer.Option(min=0, max=65535, help="Port of the Foxglove server.")]


@ros_app.command()
def launch(
    scenario: LaunchScenario = "paper1",
    duration: LaunchDuration = 0.0,
    detector: LaunchDetector = "oracle",
    weights: LaunchWeights = "",
    backend: LaunchBackend = "torch",
    rate: Rate = 1.0,
    static_map: StaticMap = "",
    log_dir: LogDir = None,
    domain_id: DomainId = None,
    foxglove: Foxglove = False,
    foxglove_port: FoxglovePort = 8765,
) -> None:
    """Start the scenario player, one detector per robot and the map builder as processes.

    Stops all of them on Ctrl-C, after --duration seconds, or when the scenario ends.

    Example: coopmap ros launch --scenario paper1 --duration 30 --detector oracle
    """
    _check_launch(detector, duration, rate, weights)
    from coopmap.detect import check_backend

    check_backend(backend, "--backend")
    import tempfile

    from rich.console import Console

    from coopmap.ros.launch import ProcessGroup, system_processes
    from coopmap.ros.player_node import scenario_robots

    robots, seg_size = scenario_robots(scenario)
    work = Path(tempfile.mkdtemp(prefix="coopmap_launch_")) if log_dir is None else log_dir
    specs = system_processes(
        robots,
        scenario,
        detector,  # type: ignore[arg-type]
        rate=rate,
        weights=weights,
        static_map=static_map or _hall_map(scenario, work),
        segmentation_size=seg_size if detector == "oracle" else (0, 0),
        extra_detector={"backend": backend},
    )
    env = {"ROS_DOMAIN_ID": str(domain_id)} if domain_id is not None else {}
    console = Console()
    console.print(f"starting {len(specs)} processes for robots {robots} (Ctrl-C stops them)")
    bridge = (
        _start_foxglove(scenario, robots, foxglove_port, domain_id, console) if foxglove else None
    )
    try:
        with ProcessGroup(specs, log_dir=log_dir) as group:
            group.start(env)
            group.wait(
                duration if duration > 0 else None,
                until_exit=None if duration > 0 else "scenario_player",
            )
            if group.poll()["scenario_player"] is not None:
                group.wait(2.0)  # let the detectors and the map builder finish the last frames
            codes = group.stop()
    finally:
        if bridge is not None:
            bridge()
    _print_codes(console, codes)


def _check_launch(detector: str, duration: float, rate: float, weights: str) -> None:
    """Raise for a bad --detector, --duration or --rate, missing wheels or weights."""
    if detector not in ("oracle", "cnn"):
        raise CoopmapError(f"--detector must be 'oracle' or 'cnn', got {detector!r}")
    if not (0 <= duration < float("inf") and 0 < rate < float("inf")):  # also NaN
        raise CoopmapError(f"--duration must be >= 0 and --rate > 0, got {duration} and {rate}")
    _need_ros()
    if detector == "cnn" and weights != "random":
        from coopmap.errors import ModelError
        from coopmap.model import default_weights_path

        path = Path(weights) if weights else default_weights_path()
        if not path.is_file():
            raise ModelError(f"weights {path} do not exist (train a model or pass --weights)")


def _hall_map(scenario: str, work: Path) -> str:
    """The scenario's hall saved as map_server files in ``work`` (the map builder gets it
    as map_server would give it); "" when the scenario has none (a tick file)."""
    from coopmap.ros.player_node import scenario_static_map

    hall = scenario_static_map(scenario)
    if hall is None:
        return ""
    work.mkdir(parents=True, exist_ok=True)
    hall.save(work / "static_map.yaml")
    return str(work / "static_map.yaml")


def _print_codes(console: Any, codes: dict[str, Any]) -> None:
    from rich.table import Table

    table = Table(title="coopmap ros launch")
    table.add_column("process")
    table.add_column("exit code", justify="right")
    for name, code in codes.items():
        table.add_row(name, str(code))
    console.print(table)


def _start_foxglove(
    scenario: str, robots: list[str], port: int, domain_id: int | None, console: Any
) -> Callable[[], None]:
    """Start the Foxglove server and a bridge node spinning in a thread of this process;
    return the function that stops both."""
    import threading

    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    from coopmap.ros.foxglove import FoxgloveView, bridge_node

    heights: dict[str, float] = {}
    if not scenario.endswith(".npz"):
        from coopmap.scenario import load_scenario_config

        heights = {r.name: r.sensor_height for r in load_scenario_config(scenario).robots}
    view = FoxgloveView(port=port)
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain_id)
    node = bridge_node(view, robots, heights, context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    thread = threading.Thread(target=executor.spin, name="foxglove-bridge", daemon=True)
    thread.start()
    console.print(f"Foxglove: open connection [bold]{view.url}[/]", highlight=False)

    def stop() -> None:
        executor.shutdown()
        node.destroy_node()
        rclpy.shutdown(context=context)
        thread.join(timeout=5)
        view.close()

    return stop


@ros_app.command("ticks")
def ticks_cmd(
    out: Path = typer.Option(..., "--out", help="The .npz tick file to write."),
    scenario: str = typer.Option("paper1", help="Scenario name or YAML file."),
    duration: float = typer.Option(5.0, help="Seconds of simulated time."),
    seed: int = typer.Option(0, help="Random seed of the scenario."),
) -> None:
    """Simulate a scenario ahead of time into a tick file that `ros play` plays at 10 Hz.

    Holds every robot's scan, pose and oracle detections and the hall's static map.
    Example: coopmap ros ticks --scenario paper1 --duration 10 --out paper1.npz
    """
    if not 0 < duration < float("inf"):  # also NaN
        raise CoopmapError(f"--duration must be > 0, got {duration}")
    if out.suffix != ".npz":
        raise CoopmapError(f"--out must end in .npz, got {out}")
    from tqdm import tqdm

    from coopmap.ros.player_node import save_ticks, scenario_static_map, scenario_ticks

    robots, dt, ticks = scenario_ticks(scenario, duration, oracle=True, seed=seed)
    frames = list(tqdm(ticks, total=round(duration / dt), desc=f"simulate {scenario}", unit="tick"))
    save_ticks(out, robots, dt, frames, scenario_static_map(scenario, seed))
    typer.echo(
        f"wrote {len(frames)} ticks of {robots} to {out} ({out.stat().st_size / 1e6:.1f} MB)"
    )


@ros_app.command("detector")
def detector_cmd(
    robot: str = typer.Option(..., help="Robot name: the node's namespace (/ROBOT/points ...)."),
    source: str = typer.Option(
        "cnn", help="cnn (the network) or oracle (forward /ROBOT/oracle/*)."
    ),
    weights: str = typer.Option(
        "", help="Checkpoint ('' = the shipped model, 'random' = untrained --preset)."
    ),
    preset: str = typer.Option("fast", help="Model preset for --weights random."),
    backend: str = typer.Option(
        "torch", help="torch, or onnx (onnxruntime: the checkpoint exported at start)."
    ),
    score_threshold: float = typer.Option(0.3, help="Drop detections below this score."),
    ground_relative: bool = typer.Option(
        False, help="Take the cloud's lowest point as the ground."
    ),
    use_sim_time: bool = typer.Option(False, help="Follow /clock."),
) -> None:
    """Run one robot's detector node: /ROBOT/points + /ROBOT/pose in, detections out."""
    if source not in ("cnn", "oracle"):
        raise CoopmapError(f"--source must be 'cnn' or 'oracle', got {source!r}")
    from coopmap.detect import check_backend

    check_backend(backend, "--backend")
    _run_node(
        "detector_node", robot, source=source, weights=weights, preset=preset,
        backend=backend, score_threshold=score_threshold, ground_relative=ground_relative,
        use_sim_time=use_sim_time,
    )  # fmt: skip


@ros_app.command("mapper")
def mapper_cmd(
    robots: list[str] = typer.Option(
        ..., "--robot", help="A robot to listen to (repeat the option)."
    ),
    static_map: str = typer.Option(
        "", help="map_server yaml of the static map ('' = an empty hall)."
    ),
    slop: float = typer.Option(
        0.05, help="Largest stamp difference of a detections/segmentation pair, s."
    ),
    rate: float = typer.Option(10.0, help="Map publishing rate, Hz."),
    mapping: str = typer.Option("default", help="Mapping preset or YAML file."),
    use_sim_time: bool = typer.Option(False, help="Follow /clock."),
) -> None:
    """Run the central map builder: /ROBOT/detections + /ROBOT/segmentation in, /map out."""
    if not (0 < rate < float("inf") and 0 <= slop < float("inf")):  # also NaN
        raise CoopmapError(f"--rate must be > 0 and --slop >= 0, got {rate} and {slop}")
    _run_node(
        "mapper_node", robots=list(robots), static_map=static_map, slop=slop, rate=rate,
        mapping=mapping, use_sim_time=use_sim_time,
    )  # fmt: skip


@ros_app.command("play")
def play_cmd(
    scenario: str = typer.Option("paper1", help="Scenario name, YAML file, or a .npz tick file."),
    rate: float = typer.Option(1.0, help="Speed factor."),
    duration: float = typer.Option(0.0, help="Seconds of simulated time (0 = the scenario's)."),
    oracle: bool = typer.Option(
        False, help="Also publish /ROBOT/oracle/detections and /segmentation."
    ),
    seed: int = typer.Option(0, help="Random seed of the scenario."),
) -> None:
    """Play a scenario: /ROBOT/points, /ROBOT/pose (and oracle detections) at 10 Hz, /clock."""
    if not (0 < rate < float("inf") and 0 <= duration < float("inf")):  # also NaN
        raise CoopmapError(f"--rate must be > 0 and --duration >= 0, got {rate} and {duration}")
    _run_node(
        "player_node", scenario=scenario, rate=rate, duration=duration, oracle=oracle, seed=seed
    )


def register(app: typer.Typer) -> None:
    """Add ``coopmap ros`` to the command line."""
    app.add_typer(ros_app, name="ros")
