"""Tests of the procedural assets (coopmap.sim.assets)."""

from __future__ import annotations

import numpy as np
import pytest

from coopmap.classes import CLASSES, NUM_CLASSES
from coopmap.errors import SimulationError
from coopmap.sim.assets import (
    BODY_SHAPES,
    MATERIALS,
    Asset,
    make_asset,
    make_clutter,
    make_hall,
    make_person,
    variants,
)

ALL_VARIANTS = [(c, v) for c in range(NUM_CLASSES) for v in variants(c)]


def _check_mesh(a: Asset, max_faces: int = 4000) -> None:
    v = np.asarray(a.mesh.vertices)
    f = np.asarray(a.mesh.faces)
    assert v.ndim == 2 and v.shape[1] == 3 and np.isfinite(v).all()
    assert f.ndim == 2 and f.shape[1] == 3 and len(f) > 0
    assert f.min() >= 0 and f.max() < len(v)
    assert len(f) <= max_faces, f"{a.name}: {len(f)} faces"
    assert a.reflectivity.shape == (len(f),) and a.reflectivity.dtype == np.float32
    assert (a.reflectivity >= 0).all() and (a.reflectivity <= 1).all()
    area = a.mesh.area_faces
    assert (area > 0).mean() > 0.99, f"{a.name}: degenerate faces"


def _check_frame(a: Asset) -> None:
    v = np.asarray(a.mesh.vertices)
    lo, hi = v.min(axis=0), v.max(axis=0)
    assert abs(lo[0] + hi[0]) < 1e-9 and abs(lo[1] + hi[1]) < 1e-9, a.name
    assert abs(lo[2]) < 1e-9, a.name
    ext = hi - lo
    np.testing.assert_allclose(a.dims, (ext[1], ext[0], ext[2]), atol=1e-9)


def test_every_class_has_two_variants() -> None:
    for c in range(NUM_CLASSES):
        assert len(variants(c)) >= 2
        assert len(set(variants(c))) == len(variants(c))


@pytest.mark.parametrize(("class_id", "variant"), ALL_VARIANTS)
def test_variant_builds_valid_mesh_in_catalogue_range(class_id: int, variant: str) -> None:
    info = CLASSES[class_id]
    rng = np.random.default_rng(class_id * 100 + len(variant))
    for _ in range(40):
        a = make_asset(class_id, rng, variant)
        assert a.class_id == class_id
        assert a.name.split("/")[:2] == [info.name, variant]
        _check_mesh(a)
        _check_frame(a)
        w, l_, h = a.dims
        lo, hi = info.dims_min, info.dims_max
        assert lo[0] <= w <= hi[0], (a.name, "w", w)
        assert lo[1] <= l_ <= hi[1], (a.name, "l", l_)
        assert lo[2] <= h <= hi[2], (a.name, "h", h)


def test_random_variants_cover_all_and_sizes_vary() -> None:
    rng = np.random.default_rng(5)
    for c in range(NUM_CLASSES):
        assets = [make_asset(c, rng) for _ in range(60)]
        seen = {a.name.split("/")[1] for a in assets}
        assert seen == set(variants(c)), (c, seen)
        dims = np.array([a.dims for a in assets])
        assert (dims.std(axis=0) > 1e-3).any(), f"class {c} has no size variation"


def test_nominal_heights_reachable() -> None:
    """The DESIGN.md §2 model height of each class lies inside the generated range."""
    rng = np.random.default_rng(11)
    for info in CLASSES:
        h = np.array([make_asset(info.id, rng).dims[2] for _ in range(80)])
        assert h.min() - 0.03 <= info.dims[2] <= h.max() + 0.03, (info.name, h.min(), h.max())


def test_deterministic_for_same_seed() -> None:
    for c in range(NUM_CLASSES):
        a = make_asset(c, np.random.default_rng(42))
        b = make_asset(c, np.random.default_rng(42))
        assert a.name == b.name
        np.testing.assert_array_equal(a.mesh.vertices, b.mesh.vertices)
        np.testing.assert_array_equal(a.mesh.faces, b.mesh.faces)
        np.testing.assert_array_equal(a.reflectivity, b.reflectivity)
    h1 = make_hall(np.random.default_rng(3))
    h2 = make_hall(np.random.default_rng(3))
    assert [a.name for a in h1] == [a.name for a in h2]
    for a, b in zip(h1, h2, strict=True):
        np.testing.assert_array_equal(a.mesh.vertices, b.mesh.vertices)


def test_different_seeds_differ() -> None:
    a = make_asset(2, np.random.default_rng(1), "office_armrests")
    b = make_asset(2, np.random.default_rng(2), "office_armrests")
    assert a.dims != b.dims


def _legs_low(a: Asset) -> np.ndarray:
    v = np.asarray(a.mesh.vertices)
    return v[v[:, 2] < 0.3 * a.dims[2]]


def test_walking_phase_moves_legs_and_is_periodic() -> None:
    for shape in range(len(BODY_SHAPES)):
        p0 = make_person(np.random.default_rng(9), shape, 0.0, "walk")
        p25 = make_person(np.random.default_rng(9), shape, 0.25, "walk")
        p1 = make_person(np.random.default_rng(9), shape, 1.0, "walk")
        p_half = make_person(np.random.default_rng(9), shape, 0.5, "walk")
        assert len(p0.mesh.vertices) == len(p25.mesh.vertices)
        np.testing.assert_allclose(p0.mesh.vertices, p1.mesh.vertices, atol=1e-9)
        # legs move: the lower-body vertices shift by centimetres over a quarter cycle
        d = np.abs(np.asarray(p0.mesh.vertices) - np.asarray(p25.mesh.vertices))
        assert d[np.asarray(p0.mesh.vertices)[:, 2] < 0.5].max() > 0.1
        # at phase 0 and 0.5 the legs pass each other (small stride); at 0.25 they are apart
        assert p25.dims[1] > p0.dims[1] + 0.15
        # half a cycle later the mirror image in the gait: same depth within a few cm
        assert abs(p_half.dims[1] - p0.dims[1]) < 0.08


def test_stride_extends_length_and_standing_is_compact() -> None:
    rng = np.random.default_rng(4)
    walk = [make_person(rng, None, 0.25, "walk").dims[1] for _ in range(30)]
    stand = [make_person(rng, None, None, "stand").dims[1] for _ in range(30)]
    assert np.mean(walk) > np.mean(stand) + 0.2


def test_eight_body_shapes_differ() -> None:
    assert len(BODY_SHAPES) >= 8
    dims = np.array(
        [make_person(np.random.default_rng(0), s, None, "stand").dims for s in range(8)]
    )
    assert len({tuple(np.round(d, 3)) for d in dims}) == 8
    assert dims[:, 2].min() >= 1.5 and dims[:, 2].max() <= 1.95
    assert dims[:, 2].max() - dims[:, 2].min() > 0.2


def test_carry_holds_a_box_in_front() -> None:
    a = make_person(np.random.default_rng(1), 0, 0.0, "carry")
    s = make_person(np.random.default_rng(1), 0, 0.0, "walk")
    assert a.name.startswith("person/carry/")
    v = np.asarray(a.mesh.vertices)
    # the carton is ahead of the torso at chest / hip height
    chest = v[(v[:, 2] > 0.9) & (v[:, 2] < 1.3)]
    vs = np.asarray(s.mesh.vertices)
    chest_s = vs[(vs[:, 2] > 0.9) & (vs[:, 2] < 1.3)]
    assert chest[:, 0].max() - chest[:, 0].min() > chest_s[:, 0].max() - chest_s[:, 0].min() + 0.2


def test_person_phase_none_draws_random_pose() -> None:
    rng = np.random.default_rng(8)
    poses = {make_asset(0, rng).name.split("/")[1] for _ in range(60)}
    assert poses == {"walk", "stand", "carry"}
    assert make_asset(0, rng, phase=0.3).name.startswith("person/walk/")


def test_bad_arguments_raise() -> None:
    rng = np.random.default_rng(0)
    with pytest.raises(SimulationError, match="class id 14"):
        make_asset(14, rng)
    with pytest.raises(SimulationError, match="unknown variant 'gaming'"):
        make_asset(2, rng, "gaming")
    with pytest.raises(SimulationError, match="pose 'sit'"):
        make_person(rng, pose="sit")
    with pytest.raises(SimulationError, match="shape 8"):
        make_person(rng, shape=8)
    with pytest.raises(SimulationError, match="too small"):
        make_hall(rng, 5.0, 30.0)


def test_clutter_is_unlabelled_and_varied() -> None:
    rng = np.random.default_rng(2)
    items = [make_clutter(rng) for _ in range(80)]
    kinds = {a.name for a in items}
    assert len(kinds) >= 6
    for a in items:
        assert a.class_id == -1 and a.name.startswith("clutter/")
        _check_mesh(a)
        _check_frame(a)
    h = np.array([a.dims[2] for a in items])
    assert h.min() < 0.5 and h.max() > 1.0


def test_hall_has_floor_walls_racks_pillars() -> None:
    rng = np.random.default_rng(0)
    hall = make_hall(rng, 40.0, 30.0)
    names = [a.name for a in hall]
    assert names.count("hall/floor") == 1
    assert names.count("hall/wall") == 4
    assert names.count("hall/pillar") >= 2
    assert names.count("hall/rack") >= 1
    for a in hall:
        assert a.class_id == -1
        _check_mesh(a, max_faces=20000)
    floor = hall[names.index("hall/floor")]
    fv = np.asarray(floor.mesh.vertices)
    assert fv[:, 2].max() == pytest.approx(0.0)
    assert fv[:, 0].min() <= -20 and fv[:, 0].max() >= 20
    assert fv[:, 1].min() <= -15 and fv[:, 1].max() >= 15
    walls = [a for a in hall if a.name == "hall/wall"]
    assert all(4.0 <= np.asarray(w.mesh.vertices)[:, 2].max() <= 6.0 for w in walls)
    # everything stands inside the walls' outline, on the floor
    for a in hall:
        v = np.asarray(a.mesh.vertices)
        assert np.abs(v[:, 0]).max() <= 20.25 + 1e-9 and np.abs(v[:, 1]).max() <= 15.25 + 1e-9
        if a.name != "hall/floor":
            assert v[:, 2].min() >= -1e-9


def test_materials_are_fractions() -> None:
    for lo, hi in MATERIALS.values():
        assert 0.0 <= lo < hi <= 1.0


def test_face_budget_per_class() -> None:
    rng = np.random.default_rng(12)
    faces = [len(make_asset(c, rng).mesh.faces) for c in range(NUM_CLASSES) for _ in range(5)]
    assert max(faces) <= 3000
    assert sum(faces) / len(faces) < 1500
