"""Start the whole graph as separate processes and stop it cleanly (no ros2 launch here).

:func:`system_processes` lists the processes of a run — the scenario player, one
detector node per robot (in namespace ``/<robot>``), the map builder — as plain
:class:`ProcessSpec` s (argv + environment). :class:`ProcessGroup` starts them, each in
its own process group, and stops them all: SIGINT first (rclpy shuts down cleanly), then
SIGTERM, then SIGKILL for whatever is still alive after ``grace`` s.

Children never outlive their launcher: on Linux each is started with
``prctl(PR_SET_PDEATHSIG, SIGKILL)``, so the kernel kills it when the launcher dies, even
by SIGKILL (a child whose launcher died before the call exits at once). A launcher that
stops normally still stops its children gently first (SIGINT ...).
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any, Literal

from coopmap.errors import CoopmapError

__all__ = ["ProcessGroup", "ProcessSpec", "node_command", "ros_arguments", "system_processes"]

_NODE_MODULES = {
    "player": "coopmap.ros.player_node",
    "detector": "coopmap.ros.detector_node",
    "mapper": "coopmap.ros.mapper_node",
}


PR_SET_PDEATHSIG = 1
"""prctl option: the signal a process gets when its parent dies (linux/prctl.h)."""
DEATH_SIGNAL = signal.SIGKILL
"""What a child gets when its launcher dies. SIGKILL, not SIGTERM: a node busy in C code
(importing torch, on a loaded machine) was seen to outlive its launcher by more than 5 s
with SIGTERM; and with the launcher gone nobody would escalate."""


def _prctl() -> Any:
    """libc's prctl, looked up in the parent (no dynamic loading after fork)."""
    if not sys.platform.startswith("linux"):
        return None
    try:
        return ctypes.CDLL(None, use_errno=True).prctl
    except (OSError, AttributeError):
        return None


def _die_with_parent(prctl: Any, parent: int) -> Callable[[], None]:
    """A ``preexec_fn``: the child gets :data:`DEATH_SIGNAL` when ``parent`` exits."""

    def preexec() -> None:
        if prctl is not None:
            prctl(PR_SET_PDEATHSIG, int(DEATH_SIGNAL), 0, 0, 0)
        if os.getppid() != parent:  # the launcher died before prctl took effect
            os._exit(1)

    return preexec


@dataclass(frozen=True)
class ProcessSpec:
    """One process: a name for logs, its argv and extra environment variables."""

    name: str
    argv: list[str]
    env: dict[str, str] = field(default_factory=dict)


def _param(name: str, value: object) -> list[str]:
    if isinstance(value, bool):
        text = "true" if value else "false"
    elif isinstance(value, list | tuple):
        text = "[" + ", ".join(_param_text(v) for v in value) + "]"
    else:
        text = _param_text(value)
    return ["-p", f"{name}:={text}"]


def _param_text(value: object) -> str:
    if isinstance(value, str):
        return f"'{value}'"
    return repr(float(value)) if isinstance(value, float) else str(value)


def ros_arguments(params: Mapping[str, object], namespace: str = "") -> list[str]:
    """``--ros-args [-r __ns:=/NS] -p name:=value ...`` for parameters and a namespace."""
    argv = ["--ros-args"]
    if namespace:
        argv += ["-r", f"__ns:=/{namespace.strip('/')}"]
    for k, v in params.items():
        argv += _param(k, v)
    return argv


def node_command(node: str, params: Mapping[str, object], namespace: str = "") -> list[str]:
    """argv that runs one coopmap node with ROS parameters (``python -m ... --ros-args``)."""
    if node not in _NODE_MODULES:
        raise CoopmapError(f"unknown node {node!r}; expected one of {sorted(_NODE_MODULES)}")
    return [sys.executable, "-m", _NODE_MODULES[node], *ros_arguments(params, namespace)]


def system_processes(
    robots: Sequence[str],
    scenario: str,
    detector: Literal["oracle", "cnn"] = "oracle",
    duration: float = 0.0,
    rate: float = 1.0,
    weights: str = "",
    preset: str = "fast",
    static_map: str = "",
    map_size: tuple[float, float] = (20.0, 20.0),
    segmentation_size: tuple[int, int] = (0, 0),
    seed: int = 0,
    extra_player: Mapping[str, object] | None = None,
    extra_detector: Mapping[str, object] | None = None,
    extra_mapper: Mapping[str, object] | None = None,
) -> list[ProcessSpec]:
    """The processes of one run: map builder, detectors, then the player (start order).

    Every node runs on the player's /clock (``use_sim_time``). ``detector`` "oracle"
    makes the player publish oracle detections that the detector nodes forward;
    "cnn" runs the network (``weights``, "" = shipped; "random" = untrained ``preset``).
    """
    if detector not in ("oracle", "cnn"):
        raise CoopmapError(f"detector must be 'oracle' or 'cnn', got {detector!r}")
    if not robots:
        raise CoopmapError("the scenario has no robots")
    mapper = {
        "robots": list(robots),
        "use_sim_time": True,
        "static_map": static_map,
        "map_size": [float(v) for v in map_size],
        "segmentation_size": [int(v) for v in segmentation_size],
        **(extra_mapper or {}),
    }
    det = {
        "source": detector,
        "weights": weights,
        "preset": preset,
        "use_sim_time": True,
        **(extra_detector or {}),
    }
    player = {
        "scenario": scenario,
        "duration": float(duration),
        "rate": float(rate),
        "oracle": detector == "oracle",
        "seed": int(seed),
        "use_sim_time": False,
        "wait_for_graph": True,
        **(extra_player or {}),
    }
    specs = [ProcessSpec("map_builder", node_command("mapper", mapper))]
    specs += [
        ProcessSpec(f"{r}/detector", node_command("detector", det, namespace=r)) for r in robots
    ]
    specs.append(ProcessSpec("scenario_player", node_command("player", player)))
    return specs


class ProcessGroup:
    """Start processes in their own process groups; stop them all, always.

    Use as a context manager; on exit every process still running gets SIGINT, then
    SIGTERM and SIGKILL after ``grace`` s each. Output goes to ``log_dir/<name>.log``
    (or is inherited when ``log_dir`` is None). If the launching process dies without
    stopping them, the kernel sends every child :data:`DEATH_SIGNAL` (Linux).
    """

    def __init__(
        self, specs: Sequence[ProcessSpec], log_dir: str | Path | None = None, grace: float = 5.0
    ) -> None:
        self.specs = list(specs)
        self.log_dir = Path(log_dir) if log_dir is not None else None
        self.grace = grace
        self.procs: dict[str, subprocess.Popen[bytes]] = {}
        self._logs: list[IO[bytes]] = []
        self._prctl = _prctl()

    def _popen(
        self, spec: ProcessSpec, env: Mapping[str, str] | None, mode: str
    ) -> subprocess.Popen[bytes]:
        out: IO[bytes] | None = None
        if self.log_dir is not None:
            out = open(self.log_dir / f"{spec.name.replace('/', '_')}.log", mode)  # noqa: SIM115
            self._logs.append(out)
        return subprocess.Popen(
            spec.argv,
            env={**os.environ, **(env or {}), **spec.env},
            stdout=out,
            stderr=subprocess.STDOUT if out is not None else None,
            start_new_session=True,
            preexec_fn=_die_with_parent(self._prctl, os.getpid()),
        )

    def start(self, env: Mapping[str, str] | None = None) -> ProcessGroup:
        """Start every process (in list order) with ``os.environ | env | spec.env``."""
        if self.log_dir is not None:
            self.log_dir.mkdir(parents=True, exist_ok=True)
        try:
            for spec in self.specs:
                self.procs[spec.name] = self._popen(spec, env, "wb")
        except BaseException:  # a failed start leaves nothing running
            self.stop()
            raise
        return self

    def poll(self) -> dict[str, int | None]:
        """Exit code of every process (None while it runs)."""
        return {name: p.poll() for name, p in self.procs.items()}

    def kill(self, name: str) -> None:
        """Stop one process (SIGINT, then harder) and forget it."""
        _stop([self.procs.pop(name)], self.grace)

    def restart(self, name: str, env: Mapping[str, str] | None = None) -> None:
        """Start process ``name`` again (after :meth:`kill` or its exit)."""
        spec = next((s for s in self.specs if s.name == name), None)
        if spec is None:
            raise CoopmapError(f"no process named {name!r}; known: {[s.name for s in self.specs]}")
        if name in self.procs and self.procs[name].poll() is None:
            raise CoopmapError(f"process {name} is still running")
        self.procs[name] = self._popen(spec, env, "ab")

    def wait(self, duration: float | None, until_exit: str | None = None) -> None:
        """Block until ``duration`` s passed, process ``until_exit`` ended, Ctrl-C or SIGTERM."""
        t_end = None if duration is None or duration <= 0 else time.monotonic() + duration

        def on_term(signum: int, frame: object) -> None:
            raise KeyboardInterrupt

        previous = signal.signal(signal.SIGTERM, on_term)
        try:
            while t_end is None or time.monotonic() < t_end:
                if until_exit is not None and self.procs[until_exit].poll() is not None:
                    return
                time.sleep(0.1)
        except KeyboardInterrupt:
            return
        finally:
            signal.signal(signal.SIGTERM, previous)

    def stop(self) -> dict[str, int | None]:
        """Stop every process (reverse start order); returns their exit codes."""
        _stop(list(reversed(self.procs.values())), self.grace)
        for f in self._logs:
            f.close()
        self._logs.clear()
        return self.poll()

    def __enter__(self) -> ProcessGroup:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()


def _signal_group(proc: subprocess.Popen[bytes], sig: int) -> None:
    with contextlib.suppress(ProcessLookupError):
        os.killpg(proc.pid, sig)


def _stop(procs: list[subprocess.Popen[bytes]], grace: float) -> None:
    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
        alive = [p for p in procs if p.poll() is None]
        if not alive:
            break
        for p in alive:
            _signal_group(p, sig)
        t_end = time.monotonic() + grace
        while time.monotonic() < t_end and any(p.poll() is None for p in alive):
            time.sleep(0.05)
    for p in procs:
        if p.poll() is None:
            with contextlib.suppress(subprocess.TimeoutExpired):  # bounded: never hang here
                p.wait(timeout=grace)
    # leftovers in a group whose leader already exited
    for p in procs:
        _signal_group(p, signal.SIGKILL)
