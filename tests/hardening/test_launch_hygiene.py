"""coopmap ros launch's process group: children end with their launcher, even on SIGKILL."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from coopmap.errors import CoopmapError
from coopmap.ros.launch import ProcessGroup, ProcessSpec

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="PR_SET_PDEATHSIG")

SLEEPER = [sys.executable, "-c", "import time; time.sleep(120)"]
LAUNCHER = """
import sys, time
from coopmap.ros.launch import ProcessGroup, ProcessSpec
sleeper = [sys.executable, "-c", "import time; time.sleep(120)"]
group = ProcessGroup([ProcessSpec(f"p{k}", sleeper) for k in range(3)]).start()
print(" ".join(str(p.pid) for p in group.procs.values()), flush=True)
time.sleep(120)
"""


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"  # a zombie has ended; only its exit status is left


def _wait_gone(pids: list[int], timeout: float) -> list[int]:
    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end and any(_alive(p) for p in pids):
        time.sleep(0.05)
    return [p for p in pids if _alive(p)]


def test_children_die_when_the_launcher_is_sigkilled() -> None:
    launcher = subprocess.Popen(
        [sys.executable, "-c", LAUNCHER], stdout=subprocess.PIPE, start_new_session=True
    )
    pids: list[int] = []
    try:
        assert launcher.stdout is not None
        pids = [int(p) for p in launcher.stdout.readline().split()]
        assert len(pids) == 3 and all(_alive(p) for p in pids)
        launcher.send_signal(signal.SIGKILL)
        launcher.wait(timeout=10)
        assert _wait_gone(pids, timeout=5.0) == []
    finally:
        for p in pids:  # only what this test started
            if _alive(p):
                os.kill(p, signal.SIGKILL)
        if launcher.poll() is None:
            launcher.kill()
            launcher.wait(timeout=10)


def test_stop_is_bounded_and_leaves_nothing(tmp_path: Path) -> None:
    stubborn = [
        sys.executable,
        "-c",
        "import signal, time; signal.signal(signal.SIGINT, signal.SIG_IGN); "
        "signal.signal(signal.SIGTERM, signal.SIG_IGN); time.sleep(120)",
    ]
    group = ProcessGroup(
        [ProcessSpec("a", SLEEPER), ProcessSpec("b", stubborn)], log_dir=tmp_path, grace=0.5
    )
    t0 = time.monotonic()
    with group:
        group.start()
        pids = [p.pid for p in group.procs.values()]
        time.sleep(0.3)
    assert time.monotonic() - t0 < 10.0
    assert _wait_gone(pids, timeout=2.0) == []
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.log", "b.log"]


def test_restart_of_an_unknown_process_is_a_clear_error() -> None:
    with pytest.raises(CoopmapError, match="no process named 'nope'"):
        ProcessGroup([ProcessSpec("a", SLEEPER)]).restart("nope")
