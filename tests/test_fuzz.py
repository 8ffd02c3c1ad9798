"""Fuzzing the input parsers: PCD headers, PointCloud2 field layouts, scenario YAML.

Property of every generated input: the parser either returns a valid result or raises a
:class:`~coopmap.errors.CoopmapError` (one clear message), within bounded time (CPU time
per example, by a SIGPROF timer, so a loaded machine does not make it flaky) and bounded
memory (tracemalloc peak per example; numpy reports its allocations to tracemalloc). Any
other exception, a hang or a large allocation fails. The tests take about 10 s of CPU
together (``max_examples`` below).
"""

from __future__ import annotations

import math
import signal
import tempfile
import tracemalloc
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from coopmap.errors import CoopmapError
from coopmap.io import read_points
from coopmap.io.pointcloud2 import pointcloud2_to_points
from coopmap.scenario.config import ScenarioConfig, load_scenario_config
from coopmap.scenario.motion import make_trajectory

MAX_PEAK = 64 << 20
"""Largest allocation peak one example may make, bytes (the inputs are a few kB)."""
MAX_CPU_S = 2.0
"""Most CPU seconds one example may take (a hang or a quadratic blow-up fails)."""
FUZZ = settings(
    max_examples=150,
    deadline=None,  # wall time varies with the load; CPU time is bounded in bounded()
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
    derandomize=True,  # the same examples in every run (a failure reproduces)
)


class CpuTimeExceeded(Exception):
    """An example ran longer than MAX_CPU_S of CPU time."""


def _on_sigprof(signum: int, frame: object) -> None:
    raise CpuTimeExceeded(f"more than {MAX_CPU_S} s of CPU time")


@contextmanager
def bounded() -> Iterator[None]:
    """Fail the block when it uses more than MAX_CPU_S CPU seconds or MAX_PEAK bytes."""
    started = not tracemalloc.is_tracing()
    if started:
        tracemalloc.start()
    tracemalloc.reset_peak()
    previous = signal.signal(signal.SIGPROF, _on_sigprof)
    signal.setitimer(signal.ITIMER_PROF, MAX_CPU_S)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_PROF, 0)
        signal.signal(signal.SIGPROF, previous)
        peak = tracemalloc.get_traced_memory()[1]
        if started:
            tracemalloc.stop()
    assert peak < MAX_PEAK, f"peak allocation {peak / 2**20:.1f} MiB"


def clear_error_or(check: Callable[[], Any]) -> Any:
    """``check()``'s value, or None when it raised a CoopmapError with a short message."""
    try:
        with bounded():
            return check()
    except CoopmapError as err:
        text = str(err)
        assert text and len(text) < 2000, f"unclear message ({len(text)} chars)"
        return None


# ------------------------------------------------------------------------------ PCD
NAMES = ["x", "y", "z", "intensity", "rgb", "ring", "_", "t", "x"]
big_ints = st.one_of(
    st.integers(-3, 40), st.sampled_from([2**31 - 1, 2**32, 2**63, 10**12, -(2**31)])
)
token = st.one_of(
    big_ints.map(str), st.sampled_from(["F", "U", "I", "X", "4", "nan", "", "1e9", "0x10"])
)


@st.composite
def pcd_files(draw: st.DrawFn) -> bytes:
    k = draw(st.integers(0, 6))
    names = [draw(st.sampled_from(NAMES)) for _ in range(k)]
    sizes = [draw(st.sampled_from(["1", "2", "4", "8", "3", "0", "-4", "99999999"])) for _ in names]
    types = [draw(st.sampled_from(["F", "U", "I", "F", "Q"])) for _ in names]
    counts = [draw(st.sampled_from(["1", "1", "2", "0", "-1", "1000000000"])) for _ in names]
    width, height = draw(big_ints), draw(st.one_of(st.just(1), big_ints))
    points = draw(st.one_of(st.just(None), big_ints))
    data = draw(st.sampled_from(["ascii", "binary", "binary_compressed", "bogus"]))
    lines = {
        "VERSION": "0.7",
        "FIELDS": " ".join(names),
        "SIZE": " ".join(sizes),
        "TYPE": " ".join(types),
        "COUNT": " ".join(counts),
        "WIDTH": str(width),
        "HEIGHT": str(height),
        "VIEWPOINT": "0 0 0 1 0 0 0",
        "POINTS": str(width * height if points is None else points),
        "DATA": data,
    }
    order = list(lines)
    for key in draw(st.lists(st.sampled_from(order), max_size=2)):  # drop a line or two
        order.remove(key) if key in order else None
    if draw(st.booleans()):  # a line with junk
        lines[draw(st.sampled_from(order or ["FIELDS"]))] = " ".join(
            draw(st.lists(token, max_size=4))
        )
    header = "".join(f"{key} {lines[key]}\n" for key in order).encode()
    if data == "ascii":
        body = "\n".join(
            " ".join(draw(st.lists(token, max_size=6))) for _ in range(draw(st.integers(0, 20)))
        ).encode()
    else:
        body = draw(st.binary(max_size=2048))
    return header + body


@FUZZ
@given(raw=pcd_files())
def test_pcd_headers(raw: bytes) -> None:
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "scan.pcd"
        path.write_bytes(raw)
        points = clear_error_or(lambda: read_points(path))
    if points is not None:
        assert points.dtype == np.float32 and points.ndim == 2 and points.shape[1] == 4


# ------------------------------------------------------------------------------ PointCloud2
@st.composite
def pointcloud2_messages(draw: st.DrawFn) -> SimpleNamespace:
    k = draw(st.integers(0, 6))
    fields = [
        SimpleNamespace(
            name=draw(st.sampled_from(["x", "y", "z", "intensity", "reflectivity", "ring", "t"])),
            offset=draw(st.one_of(st.integers(0, 40), st.sampled_from([-4, 2**31]))),
            datatype=draw(st.one_of(st.integers(1, 8), st.sampled_from([0, 9, 255]))),
            count=draw(st.one_of(st.integers(0, 3), st.just(2**20))),
        )
        for _ in range(k)
    ]
    step = draw(st.one_of(st.integers(0, 48), st.sampled_from([2**31 - 1, 2**32])))
    width = draw(st.one_of(st.integers(0, 64), st.sampled_from([2**31 - 1, 10**9])))
    height = draw(st.one_of(st.integers(0, 4), st.sampled_from([2**16, 2**31 - 1])))
    row_step = draw(st.one_of(st.just(width * step), st.integers(0, 4096), st.just(2**31)))
    data = draw(st.binary(max_size=4096))
    return SimpleNamespace(
        fields=fields,
        point_step=step,
        width=width,
        height=height,
        row_step=row_step,
        is_bigendian=draw(st.booleans()),
        data=data,
    )


@FUZZ
@given(msg=pointcloud2_messages())
def test_pointcloud2_layouts(msg: SimpleNamespace) -> None:
    points = clear_error_or(lambda: pointcloud2_to_points(msg))
    if points is not None:
        assert points.dtype == np.float32 and points.shape == (msg.height * msg.width, 4)


# ------------------------------------------------------------------------------ scenario YAML
BASE: dict[str, Any] = {
    "name": "fuzz",
    "duration": 2.0,
    "rate_hz": 10.0,
    "hall": {"size_x": 20.0, "size_y": 20.0, "resolution": 0.1},
    "robots": [
        {"name": "r1", "motion": {"type": "static", "pose": [0.0, 0.0, 0.0]}},
        {
            "name": "r2",
            "motion": {
                "type": "velocity",
                "pose": [1.0, 1.0, 90.0],
                "commands": [{"vx": 0.5, "duration": 1.0}],
            },
        },
    ],
    "actors": [
        {
            "name": "p",
            "class_name": "person",
            "motion": {"type": "waypoints", "points": [[0, 0], [3, 0]], "speed": 1.0},
        }
    ],
}
floats = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0.0, -1.0, 1e-12, 1e12, 1e300, 3600.0, 100.0]),
)
scalars = st.one_of(
    st.none(), st.booleans(), st.integers(-(10**20), 10**20), floats, st.text(max_size=30)
)
values = st.recursive(
    scalars,
    lambda inner: st.one_of(
        st.lists(inner, max_size=4), st.dictionaries(st.text(max_size=8), inner, max_size=4)
    ),
    max_leaves=20,
)
PATHS = [
    ("duration",),
    ("rate_hz",),
    ("hall", "size_x"),
    ("hall", "resolution"),
    ("hall", "centre"),
    ("robots", 0, "motion", "pose"),
    ("robots", 0, "name"),
    ("robots", 1, "motion", "commands", 0, "duration"),
    ("robots", 1, "motion", "commands", 0, "wz_deg"),
    ("actors", 0, "motion", "points"),
    ("actors", 0, "motion", "speed"),
    ("actors", 0, "class_name"),
    ("robots",),
    ("evaluation",),
]


def _set(doc: Any, path: tuple, value: Any) -> None:
    """``doc[path] = value`` where the path still exists (an earlier change may have cut it)."""
    for key in path[:-1]:
        try:
            doc = doc[key]
        except (KeyError, IndexError, TypeError):
            return
    if isinstance(doc, dict) or (
        isinstance(doc, list) and isinstance(path[-1], int) and path[-1] < len(doc)
    ):
        doc[path[-1]] = value


@st.composite
def scenario_texts(draw: st.DrawFn) -> str:
    import copy

    if draw(st.integers(0, 9)) == 0:  # now and then: any YAML-ish text
        return draw(st.text(max_size=200))
    doc = copy.deepcopy(BASE)
    for path in draw(st.lists(st.sampled_from(PATHS), min_size=1, max_size=3)):
        _set(doc, path, draw(st.one_of(values, floats)))
    text = yaml.safe_dump(doc, allow_unicode=True)
    if draw(st.booleans()):  # a one-level alias blow-up of a list
        text = "x: &x [" + ", ".join(["1"] * 9) + "]\n" + text
    return text


@FUZZ
@given(text=scenario_texts())
def test_scenario_yaml(text: str) -> None:
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "scenario.yaml"
        path.write_text(text)
        cfg = clear_error_or(lambda: load_scenario_config(path))
    if cfg is None:
        return
    assert isinstance(cfg, ScenarioConfig)
    assert math.isfinite(cfg.duration) and cfg.duration * cfg.rate_hz <= 100_000
    for spec in [r.motion for r in cfg.robots] + [a.motion for a in cfg.actors]:
        trajectory = make_trajectory(spec)
        for t in (0.0, cfg.duration / 2, cfg.duration):
            pose = trajectory.pose(t)
            assert math.isfinite(pose.x) and math.isfinite(pose.y) and math.isfinite(pose.yaw)


@pytest.mark.parametrize("text", ["", "name: x\n", ": :\n", "- 1\n"])
def test_scenario_yaml_examples(text: str) -> None:
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "scenario.yaml"
        path.write_text(text)
        assert clear_error_or(lambda: load_scenario_config(path)) is None
