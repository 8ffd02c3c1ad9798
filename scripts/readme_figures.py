#!/usr/bin/env python3
"""Regenerate the README's "Where it stands" table from the commands it names.

    python scripts/readme_figures.py                       # the README's sizes (slow)
    python scripts/readme_figures.py --quick --out figures.md   # a small, fast subset
    make figures                       # into build/figures.md (FIGURES_ARGS=--quick)

Runs, through the installed ``coopmap`` command line (each command is printed and
written under the table):

1. ``coopmap generate --out WORK/fresh --num N --seed 1001 --split test`` (a fresh test
   split; kept when it exists) and ``coopmap evaluate --data WORK/fresh/test`` with the
   shipped model: detection mAPs (standard and paper protocol), segmentation mIoU, the
   mean detection step per scan;
2. ``coopmap map --scenario paper1,paper2 --detector cnn`` and ``--detector oracle``: the
   merged map IoU and the x / y / yaw errors, the CNN's beside the paper's CNN and the
   oracle's labelled as oracle (no paper figure: the paper has no oracle run), and the
   map builder's median cycle;
3. ``coopmap map --scenario reid --detector oracle``: identity switches;
4. in this process: the BEV encoder and the PointCloud2 -> array conversion on the
   packaged real XT-32 scan (median of 30, one thread).

Prints a Markdown table (or writes it to ``--out``) with the machine, its CPU count and
the load average before and after, since other processes share the cores.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shlex
import statistics
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from coopmap.report.reference import PAPER_HEADLINE, PAPER_MAP, PAPER_TABLE4

TEST_SEED = 1001


def _run(cmd: list[str], log: dict[str, str], key: str) -> float:
    """Run ``coopmap ARGS`` (this interpreter's), note it in ``log[key]``; wall seconds."""
    shown = "coopmap " + shlex.join(cmd)
    print(f"$ {shown}", file=sys.stderr, flush=True)
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "coopmap", *cmd], check=True)
    wall = time.perf_counter() - t0
    log[key] = (log[key] + ", " if key in log else "") + f"`{shown}` ({wall:.0f} s)"
    return wall


def _load(path: Path) -> dict[str, Any]:
    return json.loads(path.read_text())


def _median_ms(fn: Any, repeats: int = 30) -> float:
    fn()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return 1e3 * statistics.median(times)


def micro_timings() -> dict[str, float]:
    """BEV encoding and PointCloud2 -> array of the packaged XT-32 scan, median ms."""
    import torch

    from coopmap.bev import BEVGeometry, encode
    from coopmap.io import read_points
    from coopmap.paths import real_scan

    torch.set_num_threads(1)
    points = read_points(real_scan("xt32_office.pcd"))
    geo = BEVGeometry()
    out = {"points": float(len(points)), "bev_ms": _median_ms(lambda: encode(points, geo))}
    try:
        from coopmap.io.pointcloud2 import array_to_pointcloud2, pointcloud2_to_array

        msg = array_to_pointcloud2(points, "sensor", 0.0)
        out["pc2_ms"] = _median_ms(lambda: pointcloud2_to_array(msg))
    except ImportError:  # no ROS 2 message packages
        pass
    return out


def _pct(v: float | None) -> str:
    return "-" if v is None else f"{100 * v:.1f} %"


def table(ev: dict, cnn: dict, oracle: dict, reid: dict, step_ms: float | None,
          micro: dict[str, float], n_test: int) -> list[str]:  # fmt: skip
    """The Markdown rows: | figure | ours | paper | command |."""
    std, pap = ev["detection"]["standard"], ev["detection"]["paper"]
    miou = ev["segmentation"]["miou_without_background"]
    p = PAPER_HEADLINE
    det_ms = ev["timings_ms"].get("total")

    def loc(m: dict) -> str:
        lo = m["localization"]
        return f"{lo['x_err']:.3f} m / {lo['y_err']:.3f} m / {lo['yaw_err']:.3f} rad"

    paper_loc = f"{p['x_err']:.3f} m / {p['y_err']:.3f} m / {p['yaw_err']:.3f} rad"
    rows = [
        ("detection mAP@0.5, standard protocol, fresh synthetic test split "
         f"({n_test} scans)", _pct(std["map@0.5"]), "-", "E"),
        ("detection mAP@0.5 / @0.1:0.9 / @0.5:0.95, paper protocol",
         " / ".join(f"{100 * pap[k]:.1f}" for k in ("map@0.5", "map@0.1:0.9", "map@0.5:0.95")),
         " / ".join(f"{100 * PAPER_MAP[k]:.1f}" for k in ("map@0.5", "map@0.1:0.9", "map@0.5:0.95"))
         + " (its test set)", "E"),
        ("segmentation mIoU without background", _pct(miou), _pct(p["miou"]), "E"),
        ("merged map IoU, paper1 + paper2, **CNN** detections", _pct(cnn["map"]["mean_iou"]),
         _pct(p["map_iou"]) + " (CNN)", "C"),
        ("merged map x / y / yaw error, **CNN**", loc(cnn), paper_loc + " (CNN)", "C"),
        ("merged map IoU, paper1 + paper2, **oracle** detections (ground truth + noise)",
         _pct(oracle["map"]["mean_iou"]), "- (no oracle run)", "O"),
        ("merged map x / y / yaw error, **oracle**", loc(oracle), "-", "O"),
        ("re-identification: id switches, reid scenario (oracle)",
         str((reid.get("tracking") or {}).get("id_switches", "-")), "-", "R"),
        ("detection step (filter + BEV + CNN + decode), mean per scan, 2 threads",
         "-" if det_ms is None else f"{det_ms:.0f} ms",
         f"{1e3 * PAPER_TABLE4['prediction']:.1f} ms (network + decoding, GPU)", "E"),
        ("map builder cycle, paper1, 3 robots, median",
         "-" if step_ms is None else f"{step_ms:.2f} ms",
         f"{1e3 * PAPER_TABLE4['aggregation']:.1f} ms", "O"),
        (f"BEV encoding, real XT-32 scan ({micro['points']:,.0f} points), one thread, median",
         f"{micro['bev_ms']:.2f} ms", f"{1e3 * PAPER_TABLE4['bev']:.1f} ms", "S"),
    ]  # fmt: skip
    if "pc2_ms" in micro:
        rows.append(("PointCloud2 -> array, same scan, median", f"{micro['pc2_ms']:.3f} ms",
                     f"{1e3 * PAPER_TABLE4['pointcloud2_to_array']:.1f} ms", "S"))  # fmt: skip
    out = ["| | ours | paper | from |", "|---|---|---|---|"]
    out += [f"| {a} | {b} | {c} | [{d}] |" for a, b, c, d in rows]
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--work", type=Path, default=Path("build/figures"), help="scratch folder")
    ap.add_argument("--out", type=Path, default=None, help="Markdown file (default: stdout)")
    ap.add_argument("--samples", type=int, default=None, help="fresh test scans (README: 300)")
    ap.add_argument("--duration", type=float, default=None,
                    help="seconds of each scenario (default: the scenario's)")  # fmt: skip
    ap.add_argument("--quick", action="store_true",
                    help="a small, fast subset: 40 test scans, 6 s scenarios")  # fmt: skip
    ap.add_argument("--weights", type=Path, default=None, help="default: the shipped model")
    ap.add_argument("--reid-duration", type=float, default=None,
                    help="seconds of the reid scenario (default: its 20 s, which the "
                    "re-identification needs)")  # fmt: skip
    args = ap.parse_args(argv)
    n = args.samples or (40 if args.quick else 300)
    dur = 6.0 if args.quick and args.duration is None else args.duration
    work: Path = args.work
    log: dict[str, str] = {}
    load0 = os.getloadavg()
    t_start = time.perf_counter()
    fresh = work / f"fresh_{n}"
    if not (fresh / "test" / "meta.json").is_file() and not (fresh / "meta.json").is_file():
        _run(["generate", "--out", str(fresh), "--num", str(n), "--seed", str(TEST_SEED),
              "--split", "test"], log, "G")  # fmt: skip
    weights = ["--weights", str(args.weights)] if args.weights else []
    _run(
        ["evaluate", "--data", str(fresh / "test"), "--out", str(work / "eval"), *weights], log, "E"
    )
    extra = ["--no-gif"] + (["--duration", f"{dur:g}"] if dur else [])
    runs = {}
    for det, key in (("cnn", "C"), ("oracle", "O")):
        _run(["map", "--scenario", "paper1,paper2", "--detector", det, "--out",
              str(work / f"map_{det}"), *extra, *(weights if det == "cnn" else [])], log, key)  # fmt: skip
        runs[key] = _load(work / f"map_{det}" / "metrics.json")
    reid_dur = ["--duration", f"{args.reid_duration:g}"] if args.reid_duration else []
    _run(["map", "--scenario", "reid", "--detector", "oracle", "--out", str(work / "reid"),
          "--no-gif", *reid_dur], log, "R")  # fmt: skip
    micro = micro_timings()
    step = _load(work / "map_oracle" / "paper1" / "metrics.json")["timings"].get("builder_step")
    rows = table(
        _load(work / "eval" / "metrics.json"), runs["C"], runs["O"],
        _load(work / "reid" / "metrics.json"), step["median_ms"] if step else None, micro, n,
    )  # fmt: skip
    load1 = os.getloadavg()
    cpus = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    lines = [
        f"Measured on {platform.machine()}, {cpus} CPU cores ({platform.processor() or '-'}), "
        f"Python {platform.python_version()}; load average {load0[0]:.1f} before, "
        f"{load1[0]:.1f} after; {time.perf_counter() - t_start:.0f} s in all"
        + (" (`--quick`: a small subset, not the README's sizes)" if args.quick else "")
        + ".",
        "",
        *rows,
        "",
        *(f"[{k}] {log[k]}  " for k in "ECOR"),
        "[S] `python scripts/readme_figures.py` (this script, in-process; one thread)",
        "",
        "The paper's figures: its Tables 1, 3 and 4 (its own test set, its CNN on its "
        "scenarios 1 and 2, its GPU machine); `coopmap.report.reference` holds them.",
    ]
    if "G" in log:
        lines.append(f"Test split made by {log['G']}.")
    text = "\n".join(lines) + "\n"
    if args.out is None:
        sys.stdout.write(text)
    else:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(text)
        print(f"wrote {args.out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
