"""``coopmap bag``: record, merge, play and inspect rosbag2 bags (sqlite3 or MCAP)."""

from __future__ import annotations

from pathlib import Path

import typer

from coopmap.errors import CoopmapError

bag_app = typer.Typer(
    name="bag",
    help="rosbag2 bags with the rosbags library: record topics, merge bags in time order, play them back.",
    no_args_is_help=True,
)

_STORAGES = ("mcap", "sqlite3")


def _check_storage(storage: str) -> None:
    if storage not in _STORAGES:
        raise CoopmapError(f"--storage must be one of {', '.join(_STORAGES)}, got {storage!r}")


def _need_ros() -> None:
    from coopmap.ros import ros_available

    if not ros_available():
        raise CoopmapError(
            "the ROS 2 wheels (rclpy, message packages) are not installed: pip install -e '.[ros]'"
        )


def _print_info(path: Path) -> None:
    from rich.console import Console
    from rich.table import Table

    from coopmap.ros.bag import bag_info

    info = bag_info(path)
    table = Table(title=f"{path}: {info['messages']} messages, {info['duration']:.2f} s")
    table.add_column("topic")
    table.add_column("type")
    table.add_column("messages", justify="right")
    for topic, t in sorted(info["topics"].items()):
        table.add_row(topic, t["type"], str(t["count"]))
    Console().print(table)


@bag_app.command()
def record(
    out: Path = typer.Argument(..., help="The bag directory to write."),
    topics: list[str] | None = typer.Argument(
        None, help="Topics to record (none: every topic that appears)."
    ),
    duration: float = typer.Option(0.0, help="Stop after this many seconds (0: on Ctrl-C)."),
    storage: str = typer.Option("mcap", help="mcap or sqlite3."),
    overwrite: bool = typer.Option(
        False, help="Replace OUT if it is a bag (anything else there is refused)."
    ),
) -> None:
    """Record topics into a bag (receive-time stamps), like ros2 bag record.

    The bag is written into a hidden sibling (.OUT.partial-*/OUT) and moved to OUT when
    recording stops; an old bag at OUT is replaced only then.

    Example: coopmap bag record runs/r1 /r1/detections /r1/segmentation --duration 60
    """
    _check_storage(storage)
    if not 0 <= duration < float("inf"):  # also NaN
        raise CoopmapError(f"--duration must be a finite number >= 0, got {duration}")
    if out.exists() and not overwrite:
        raise CoopmapError(f"{out} exists already (pass --overwrite to replace it)")
    _need_ros()
    from coopmap.ros.bag_nodes import record as record_bag

    count = record_bag(out, topics or None, duration or None, storage, overwrite)  # type: ignore[arg-type]
    typer.echo(f"recorded {count} messages")
    if count:
        _print_info(out)


@bag_app.command()
def merge(
    inputs: list[Path] = typer.Argument(..., help="Bags to merge."),
    out: Path = typer.Option(..., "--out", "-o", help="The merged bag directory."),
    storage: str = typer.Option("mcap", help="mcap or sqlite3."),
    overwrite: bool = typer.Option(
        False, help="Replace OUT if it is a bag (anything else there is refused)."
    ),
) -> None:
    """Merge bags into one, every message in time order (the paper's per-robot workflow).

    OUT may not be one of the inputs (or a folder above one); it is written into a hidden
    sibling and moved into place at the end.

    Example: coopmap bag merge runs/r1 runs/r2 runs/r3 --out runs/all
    """
    _check_storage(storage)
    from coopmap.ros.bag import merge_bags

    count = merge_bags(inputs, out, storage, overwrite)  # type: ignore[arg-type]
    typer.echo(f"merged {count} messages from {len(inputs)} bags")
    _print_info(out)


@bag_app.command()
def play(
    bag: Path = typer.Argument(..., help="The bag directory."),
    rate: float = typer.Option(1.0, help="Speed factor."),
    topics: list[str] | None = typer.Option(None, "--topic", help="Play only this topic (repeat)."),
    clock: bool = typer.Option(False, help="Publish /clock with the bag time."),
    loop: bool = typer.Option(False, help="Start again at the end."),
    delay: float = typer.Option(1.0, help="Seconds to wait before the first message."),
    wait_for: list[str] | None = typer.Option(
        None, "--wait-for", help="Wait (up to 30 s) until this topic has a subscriber (repeat)."
    ),
) -> None:
    """Publish a bag with its original timing.

    Example: coopmap bag play runs/all --clock --rate 2
    """
    if not (0 < rate < float("inf") and 0 <= delay < float("inf")):  # also NaN
        raise CoopmapError(f"--rate must be > 0 and --delay >= 0, got {rate} and {delay}")
    _need_ros()
    from coopmap.ros.bag_nodes import play as play_bag

    count = play_bag(bag, rate, topics or None, clock, loop, delay, wait_for or ())
    typer.echo(f"published {count} messages")


@bag_app.command()
def info(bag: Path = typer.Argument(..., help="The bag directory.")) -> None:
    """List a bag's topics, types and message counts."""
    _print_info(bag)


def register(app: typer.Typer) -> None:
    """Add ``coopmap bag`` to the command line."""
    app.add_typer(bag_app, name="bag")
