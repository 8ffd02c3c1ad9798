"""Floor and tilt estimation: recovered poses, the lowest dominant plane, no-floor scans, the
support-level fallback, levelling, and the stream smoother."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from coopmap.ground import (
    FloorEstimate,
    FloorPose,
    FloorSmoother,
    estimate_floor,
    level_points,
    rotation,
)


def room(rng: np.random.Generator, floor: bool = True, n_floor: int = 20_000) -> np.ndarray:
    """(N, 4) points in the floor frame (floor z = 0): a rotating LiDAR's floor (density
    ~ 1/r, 1 cm noise), walls 11 m away, a ceiling at 3 m, two tables (0.75 m tops, legs)."""
    parts = []
    if floor:
        r = rng.uniform(0.3, 12, n_floor)  # uniform in r: density ~ 1/r, like a LiDAR
        a = rng.uniform(-np.pi, np.pi, n_floor)
        parts.append(np.column_stack([r * np.cos(a), r * np.sin(a), rng.normal(0, 0.01, n_floor)]))
    a = rng.uniform(-np.pi, np.pi, 6000)
    parts.append(np.column_stack([11 * np.cos(a), 11 * np.sin(a), rng.uniform(0, 3, 6000)]))
    parts.append(np.column_stack([rng.uniform(-10, 10, (3000, 2)), np.full(3000, 3.0)]))
    for cx, cy in ((2.0, 1.0), (-3.0, 2.5)):  # table tops and legs
        top = np.column_stack(
            [rng.uniform(cx - 0.8, cx + 0.8, 1500), rng.uniform(cy - 0.4, cy + 0.4, 1500)]
        )
        parts.append(np.column_stack([top, np.full(1500, 0.75)]))
        for lx in (cx - 0.75, cx + 0.75):
            for ly in (cy - 0.35, cy + 0.35):
                parts.append(
                    np.column_stack([np.full(60, lx), np.full(60, ly), np.linspace(0.0, 0.75, 60)])
                )
    pts = np.vstack(parts)
    return np.column_stack([pts, rng.uniform(0, 1, len(pts))])


def to_sensor(points_floor: np.ndarray, pose: FloorPose) -> np.ndarray:
    """Floor frame -> sensor frame: p_s = R^T (p_f - [0, 0, h])."""
    out = points_floor.astype(np.float64).copy()
    out[:, :3] = (points_floor[:, :3] - [0.0, 0.0, pose.height]) @ rotation(pose.roll, pose.pitch)
    return out.astype(np.float32)


@pytest.mark.parametrize("seed", range(6))
def test_recovers_height_roll_pitch(seed: int) -> None:
    rng = np.random.default_rng(seed)
    pose = FloorPose(
        rng.uniform(0.3, 2.0), *np.radians(rng.uniform(-5, 5, 2)).tolist()
    )  # the randomised simulator's range
    est = estimate_floor(to_sensor(room(rng), pose))
    assert est.ok and est.method == "plane", est
    assert est.height == pytest.approx(pose.height, abs=0.01)
    assert math.degrees(abs(est.roll - pose.roll)) < 0.2
    assert math.degrees(abs(est.pitch - pose.pitch)) < 0.2
    assert 0.2 < est.inlier_ratio <= 1.0


def test_levelling_puts_the_fitted_floor_at_min_z() -> None:
    rng = np.random.default_rng(7)
    floor_pts = room(rng)
    pose = FloorPose(1.2, math.radians(3), math.radians(-4))
    scan = to_sensor(floor_pts, pose)
    levelled = level_points(scan, estimate_floor(scan).pose(), floor_z=-0.5)
    # every point is back where it was in the floor frame, 0.5 m lower
    np.testing.assert_allclose(levelled[:, :3], floor_pts[:, :3] + [0, 0, -0.5], atol=0.02)
    np.testing.assert_array_equal(levelled[:, 3], scan[:, 3])


def test_stray_points_under_the_floor_and_a_big_table_do_not_win() -> None:
    rng = np.random.default_rng(8)
    pts = room(rng, n_floor=6000)
    # a huge table top right by the sensor (more points than the floor) ...
    top = np.column_stack([rng.uniform(-1.5, 1.5, (20_000, 2)), np.full(20_000, 0.4)])
    # ... and multipath ghosts 0.1-1.8 m under the floor
    ghosts = np.column_stack([rng.uniform(-8, 8, (300, 2)), rng.uniform(-1.8, -0.1, 300)])
    extra = np.column_stack([np.vstack([top, ghosts]), np.zeros(20_300)])
    est = estimate_floor(to_sensor(np.vstack([pts, extra]), FloorPose(0.9)))
    assert est.ok and est.height == pytest.approx(0.9, abs=0.01), est
    assert math.degrees(abs(est.roll)) < 0.3 and math.degrees(abs(est.pitch)) < 0.3


def test_no_floor_is_reported_not_invented() -> None:
    rng = np.random.default_rng(9)
    a = rng.uniform(-np.pi, np.pi, 5000)  # glass below 1 m: nothing reaches the floor
    walls = np.column_stack([11 * np.cos(a), 11 * np.sin(a), rng.uniform(1.0, 3.0, 5000)])
    est = estimate_floor(to_sensor(np.column_stack([walls, np.zeros(5000)]), FloorPose(0.5)))
    assert not est.ok and "floor inliers" in est.reason  # the failed fit's values are kept
    assert not estimate_floor(np.zeros((0, 4))).ok
    empty = estimate_floor(np.full((100, 3), np.nan))
    assert empty.reason.startswith("only 0 candidate") and math.isnan(empty.height)
    # the as_dict form is JSON-ready and keeps the reason
    d = empty.as_dict()
    assert d["ok"] is False and d["height"] is None and d["method"] == "none"


def test_floor_without_returns_falls_back_to_the_support_level() -> None:
    """A black carpet: no floor points, but table legs and walls stand on the floor."""
    rng = np.random.default_rng(10)
    pts = room(rng, floor=False)
    legs = []
    for cx in np.arange(-6, 7, 1.5):  # chairs' feet all over the room
        for cy in (-4.0, -1.5, 2.0, 4.5):
            legs.append(
                np.column_stack([np.full(20, cx), np.full(20, cy), np.linspace(0, 0.45, 20)])
            )
    pts = np.vstack([pts, np.column_stack([np.vstack(legs), np.zeros(20 * len(legs))])])
    est = estimate_floor(to_sensor(pts, FloorPose(0.76)))
    assert est.ok and est.method == "support" and est.roll == est.pitch == 0.0, est
    assert est.height == pytest.approx(0.76, abs=0.03)
    assert not estimate_floor(to_sensor(pts, FloorPose(0.76)), support=False).ok


def test_deterministic_and_float32_or_float64() -> None:
    scan = to_sensor(room(np.random.default_rng(11)), FloorPose(0.6, 0.02, 0.01))
    a, b = estimate_floor(scan), estimate_floor(scan.astype(np.float64))
    assert a == estimate_floor(scan)
    assert a.height == pytest.approx(b.height, abs=1e-4)


def test_smoother_blends_resets_on_jumps_and_holds_without_floor() -> None:
    def est(h: float, roll: float = 0.0, ok: bool = True) -> FloorEstimate:
        return FloorEstimate(h, roll, 0.0, 0.5, ok)

    s = FloorSmoother(weight=0.5, reset_height=0.15)

    def update(e: FloorEstimate) -> FloorPose:
        pose = s.update(e)
        assert pose is not None
        return pose

    assert s.update(est(1.0, ok=False)) is None  # nothing yet
    assert update(est(0.50)).height == pytest.approx(0.50)
    assert update(est(0.54)).height == pytest.approx(0.52)
    assert update(est(0.0, ok=False)).height == pytest.approx(0.52)  # holds
    assert update(est(0.90)).height == pytest.approx(0.90)  # a jump: restart
    assert update(est(0.90, roll=math.radians(3))).roll == pytest.approx(math.radians(3))
    s.reset()
    assert s.pose is None
    with pytest.raises(ValueError, match="weight"):
        FloorSmoother(weight=1.0)


# --- references recorded from the code before the issue-14 refactor -----------------------
# `estimate_floor` must return exactly these estimates (every field, floats bit for bit):
# the two packaged real scans (XT-32: support level; VLP-16: no floor) and synthetic rooms
# covering the plane fit, its rejections and the support fallback. Rewrite them only for a
# deliberate change of the method: `python tests/test_ground.py` prints the table.


def _real(name: str) -> np.ndarray:
    from coopmap.io import read_points
    from coopmap.paths import real_scan

    return read_points(real_scan(name))


def _carpet_room() -> np.ndarray:
    rng = np.random.default_rng(10)
    pts = room(rng, floor=False)
    legs = [
        np.column_stack([np.full(20, cx), np.full(20, cy), np.linspace(0, 0.45, 20)])
        for cx in np.arange(-6, 7, 1.5)
        for cy in (-4.0, -1.5, 2.0, 4.5)
    ]
    return np.vstack([pts, np.column_stack([np.vstack(legs), np.zeros(20 * len(legs))])])


def _reference_cases() -> dict[str, tuple[np.ndarray, dict[str, object]]]:
    cases: dict[str, tuple[np.ndarray, dict[str, object]]] = {
        "xt32_office": (_real("xt32_office.pcd"), {}),
        "vlp16_office": (_real("vlp16_office.pcd"), {}),
        "vlp16_office_no_support": (_real("vlp16_office.pcd"), {"support": False}),
    }
    for seed in range(4):
        rng = np.random.default_rng(seed)
        pose = FloorPose(rng.uniform(0.3, 2.0), *np.radians(rng.uniform(-5, 5, 2)).tolist())
        cases[f"room_{seed}"] = (to_sensor(room(rng), pose), {})
    tilted = to_sensor(room(np.random.default_rng(20)), FloorPose(1.1, 0.05, -0.07))
    cases["room_tilted_seed3_thr05"] = (tilted, {"seed": 3, "threshold": 0.05})
    cases["room_tilted_max_tilt_2"] = (tilted, {"max_tilt_deg": 2.0})
    cases["room_sparse"] = (
        to_sensor(room(np.random.default_rng(21), n_floor=300), FloorPose(0.5)),
        {},
    )
    cases["carpet"] = (to_sensor(_carpet_room(), FloorPose(0.76)), {})
    cases["carpet_no_support"] = (to_sensor(_carpet_room(), FloorPose(0.76)), {"support": False})
    line = np.column_stack([np.linspace(1, 8, 500), np.zeros(500), np.full(500, -0.5)])
    cases["floor_on_a_line"] = (line, {})
    cases["floor_on_a_line_no_support"] = (line, {"support": False})
    rng = np.random.default_rng(22)  # a 0.2 m wide strip of floor: the tilt is undetermined
    strip = np.column_stack([rng.uniform(1, 8, 3000), rng.uniform(-0.1, 0.1, 3000)])
    strip = np.column_stack([strip, rng.normal(-0.6, 0.005, 3000)])
    cases["floor_strip"] = (strip, {"support": False})
    cases["floor_too_low"] = (strip, {"support": False, "max_height": 0.55})
    cases["empty"] = (np.zeros((0, 4)), {})
    return cases


nan = math.nan  # the recorded reprs spell NaN as nan
# Recorded on main 833776e.
GROUND_REFERENCES: dict[str, FloorEstimate] = {
    "xt32_office": FloorEstimate(
        height=0.7571853697299957,
        roll=0.0,
        pitch=0.0,
        inlier_ratio=0.010164815218180499,
        ok=True,
        inliers=140,
        method="support",
        reason="no floor plane (798 points lie under the plane 0.16 m below the sensor (946 on it)); 0 points under the support level",
    ),
    "vlp16_office": FloorEstimate(
        height=0.2317984168312439,
        roll=-0.09078250966055906,
        pitch=0.10221870355353604,
        inlier_ratio=0.02925413130861992,
        ok=False,
        inliers=131,
        method="plane",
        reason="131 floor inliers (< 150)",
    ),
    "vlp16_office_no_support": FloorEstimate(
        height=0.2317984168312439,
        roll=-0.09078250966055906,
        pitch=0.10221870355353604,
        inlier_ratio=0.02925413130861992,
        ok=False,
        inliers=131,
        method="plane",
        reason="131 floor inliers (< 150)",
    ),
    "room_0": FloorEstimate(
        height=1.3830289830187636,
        roll=-0.04015171399050462,
        pitch=-0.08012358679260816,
        inlier_ratio=0.6724898236092266,
        ok=True,
        inliers=19825,
        method="plane",
        reason="",
    ),
    "room_1": FloorEstimate(
        height=1.1700697409936065,
        roll=0.07865012744969647,
        pitch=-0.062071318311220994,
        inlier_ratio=0.6826539044208787,
        ok=True,
        inliers=19827,
        method="plane",
        reason="",
    ),
    "room_2": FloorEstimate(
        height=0.7447750728459551,
        roll=-0.03519598560532783,
        pitch=0.054859285294829925,
        inlier_ratio=0.7070343154740673,
        ok=True,
        inliers=19821,
        method="plane",
        reason="",
    ),
    "room_3": FloorEstimate(
        height=0.44530773181485056,
        roll=-0.045988447798927454,
        pitch=0.05261764238785187,
        inlier_ratio=0.7580534351145038,
        ok=True,
        inliers=19861,
        method="plane",
        reason="",
    ),
    "room_tilted_seed3_thr05": FloorEstimate(
        height=1.0997127465862098,
        roll=0.04999416501350377,
        pitch=-0.07002137613968853,
        inlier_ratio=0.6900916479335985,
        ok=True,
        inliers=19954,
        method="plane",
        reason="",
    ),
    "room_tilted_max_tilt_2": FloorEstimate(
        height=2.101224184036255,
        roll=0.0,
        pitch=0.0,
        inlier_ratio=0.0030937004524536913,
        ok=True,
        inliers=80,
        method="support",
        reason="no floor plane (3252 points lie under the plane 1.48 m below the sensor (671 on it)); 0 points under the support level",
    ),
    "room_sparse": FloorEstimate(
        height=0.48826892855850207,
        roll=0.00018147193517875063,
        pitch=-0.00022420060429611564,
        inlier_ratio=0.057619514930604236,
        ok=True,
        inliers=411,
        method="plane",
        reason="",
    ),
    "carpet": FloorEstimate(
        height=0.7471808791160583,
        roll=0.0,
        pitch=0.0,
        inlier_ratio=0.020985103838208112,
        ok=True,
        inliers=193,
        method="support",
        reason="no floor plane (103 points lie under the plane 0.65 m below the sensor (259 on it)); 0 points under the support level",
    ),
    "carpet_no_support": FloorEstimate(
        height=0.6524277059301338,
        roll=0.0032654252071502884,
        pitch=-0.0003260422362541464,
        inlier_ratio=0.028161356964227467,
        ok=False,
        inliers=259,
        method="plane",
        reason="103 points lie under the plane 0.65 m below the sensor (259 on it)",
    ),
    "floor_on_a_line": FloorEstimate(
        height=0.5,
        roll=0.0,
        pitch=0.0,
        inlier_ratio=1.0,
        ok=True,
        inliers=500,
        method="support",
        reason="no floor plane (no near-horizontal plane below the sensor); 0 points under the support level",
    ),
    "floor_on_a_line_no_support": FloorEstimate(
        height=nan,
        roll=0.0,
        pitch=0.0,
        inlier_ratio=0.0,
        ok=False,
        inliers=0,
        method="none",
        reason="no near-horizontal plane below the sensor",
    ),
    "floor_strip": FloorEstimate(
        height=0.5998585841505386,
        roll=0.0011538301569618671,
        pitch=-1.8205528330838462e-05,
        inlier_ratio=1.0,
        ok=False,
        inliers=3000,
        method="plane",
        reason="floor inliers spread 0.06 m (< 0.6 m)",
    ),
    "floor_too_low": FloorEstimate(
        height=nan,
        roll=0.0,
        pitch=0.0,
        inlier_ratio=0.0,
        ok=False,
        inliers=0,
        method="none",
        reason="no near-horizontal plane below the sensor",
    ),
    "empty": FloorEstimate(
        height=nan,
        roll=0.0,
        pitch=0.0,
        inlier_ratio=0.0,
        ok=False,
        inliers=0,
        method="none",
        reason="no points",
    ),
}


def _record_ground() -> str:  # pragma: no cover - run by hand
    rows = [f"    {k!r}: {estimate_floor(p, **kw)!r}," for k, (p, kw) in _reference_cases().items()]
    return "GROUND_REFERENCES: dict[str, FloorEstimate] = {\n" + "\n".join(rows) + "\n}"


def test_estimates_equal_the_recorded_references() -> None:
    cases = _reference_cases()
    assert sorted(cases) == sorted(GROUND_REFERENCES)
    for name, (points, kwargs) in cases.items():
        got, want = estimate_floor(points, **kwargs), GROUND_REFERENCES[name]
        if math.isnan(want.height):  # NaN != NaN: compare the other fields
            assert math.isnan(got.height), (name, got)
            got = dataclasses.replace(got, height=want.height)
        assert got == want, (name, got, want)


if __name__ == "__main__":  # pragma: no cover
    print(_record_ground())
