"""Bit-for-bit references of the procedural assets and the scene sampler.

The generated datasets and the trained models depend on every random draw of the
simulator, so a refactor of ``coopmap.sim`` must leave each mesh, material and the state
of the random stream exactly as they were. Each digest below is a SHA-256 (first 16 hex
digits) over the name, class id, dims, vertices (float64), faces (int64), face
reflectivity (float32) and the generator's next draw after building, of every variant of
every class for three seeds (and of clutter, hall and whole scenes); floats are rounded
to 1e-6 first, so that the digests are those of the geometry, not of the CPU's last bit. The references were
recorded from the code before the issue-14 refactor; a change to any of them means that
datasets generated with the same seed are no longer the same.
"""

from __future__ import annotations

import hashlib

import numpy as np
import pytest

from coopmap.classes import NUM_CLASSES
from coopmap.sim.assets import (
    BODY_SHAPES,
    POSES,
    Asset,
    make_asset,
    make_clutter,
    make_hall,
    make_person,
)
from coopmap.sim.assets import variants as class_variants
from coopmap.sim.generate import load_generator_config
from coopmap.sim.scene import Scene, sample_scene

SEEDS = (0, 1, 2)


def _feed(h: hashlib._Hash, *arrays: object) -> None:
    for a in arrays:
        if isinstance(a, str):
            h.update(a.encode())
        else:
            arr = np.ascontiguousarray(_portable(np.asarray(a)))
            h.update(str(arr.dtype).encode() + str(arr.shape).encode())
            h.update(arr.tobytes())


def _portable(a: np.ndarray) -> np.ndarray:
    """Floats rounded to 1e-6 (1 um for coordinates), -0.0 made 0.0: numpy's SIMD sin / cos
    differ in the last bit between CPUs (the same code gave other digests of the exact
    floats on an AVX2 AMD EPYC than on the AVX512 Intel machine that recorded them)."""
    if a.dtype.kind != "f":
        return a
    return np.round(a, ROUND_DECIMALS) + a.dtype.type(0.0)


ROUND_DECIMALS = 6


def _feed_asset(h: hashlib._Hash, a: Asset) -> None:
    _feed(
        h,
        a.name,
        np.array([a.class_id], np.int64),
        np.array(a.dims, np.float64),
        np.asarray(a.mesh.vertices, np.float64),
        np.asarray(a.mesh.faces, np.int64),
        np.asarray(a.reflectivity, np.float32),
    )


def _after(h: hashlib._Hash, rng: np.random.Generator) -> None:
    """Fold in the generator's next draw: the same number of draws were consumed."""
    _feed(h, np.array([rng.integers(2**62)], np.int64))


def _digest(h: hashlib._Hash) -> str:
    return h.hexdigest()[:16]


def _variant_cases() -> list[tuple[int, str | None]]:
    cases: list[tuple[int, str | None]] = []
    for cid in range(NUM_CLASSES):
        cases += [(cid, v) for v in class_variants(cid)]
        cases.append((cid, None))
    return cases


def asset_digest(class_id: int, variant: str | None) -> str:
    h = hashlib.sha256()
    for seed in SEEDS:
        rng = np.random.default_rng(seed)
        _feed_asset(h, make_asset(class_id, rng, variant))
        _after(h, rng)
    return _digest(h)


def person_digest(shape: int, pose: str) -> str:
    h = hashlib.sha256()
    for seed, phase in zip(SEEDS, (None, 0.0, 0.63), strict=True):
        rng = np.random.default_rng(100 + seed)
        _feed_asset(h, make_person(rng, shape=shape, phase=phase, pose=pose))
        _after(h, rng)
    return _digest(h)


def clutter_digest(tall_p: float) -> str:
    """40 seeds, so that every clutter kind (and every tall kind) is built."""
    h = hashlib.sha256()
    for seed in range(40):
        rng = np.random.default_rng(seed)
        _feed_asset(h, make_clutter(rng, tall_p=tall_p))
        _after(h, rng)
    return _digest(h)


def hall_digest(seed: int) -> str:
    h = hashlib.sha256()
    rng = np.random.default_rng(seed)
    for a in make_hall(rng, size_x=30.0, size_y=22.0):
        _feed_asset(h, a)
    _after(h, rng)
    return _digest(h)


def scene_digest(preset: str, seed: int) -> str:
    cfg = load_generator_config(preset).scene
    rng = np.random.default_rng(seed)
    scene: Scene = sample_scene(cfg, rng, hall_seed=seed % 3)
    h = hashlib.sha256()
    _feed(h, np.array([scene.sensor_height, scene.roll, scene.pitch], np.float64))
    for o in scene.objects:
        _feed_asset(h, o.asset)
        _feed(h, np.array([o.pose.x, o.pose.y, o.pose.yaw, o.instance_id], np.float64))
    for s in scene.static:
        _feed(h, s.name, s.vertices, s.faces, np.asarray(s.reflectivity, np.float32))
    _after(h, rng)
    return _digest(h)


# Recorded by `python tests/sim/test_asset_references.py` on main 833776e.
ASSETS: dict[str, str] = {
    "0/walk": "4b69ab990d85cc5c",
    "0/stand": "edb7dd8a444a8b35",
    "0/carry": "806da0c31789434c",
    "0/None": "23db2dde039a6522",
    "1/round": "0a53a5e97bde5aed",
    "1/square": "e2e1ae62e4ae1b4b",
    "1/pedal": "4616a32497815123",
    "1/None": "c9e204f9a496c72b",
    "2/office_armrests": "d21e214e208d99b2",
    "2/office_plain": "c4362ba78ef5b974",
    "2/office_highback": "309e717d76963b78",
    "2/None": "57c0b65894fa6cab",
    "3/carton": "a58ab55a3a369745",
    "3/stacked": "7ac28e8bf6009bdd",
    "3/wrapped": "8909669c2a8480dd",
    "3/crate": "add747bb0ab1f62e",
    "3/None": "46ef9fd1f4ba5bbd",
    "4/four_legs": "64145e5b67c9b80e",
    "4/frame": "31c2d98df4eb947f",
    "4/workbench": "9ff4733cd4405ff7",
    "4/None": "b9cbd6fc8ab78fe9",
    "5/wheelie": "bb8c6afc43e89042",
    "5/round_tall": "f423ba820e247838",
    "5/sorting": "a968ac1c3d8f242f",
    "5/None": "b88f3e9e6da397bf",
    "6/shelf": "c4cd433813b6aa90",
    "6/platform": "ab60525a150862d5",
    "6/cage": "0bc68440e8d52d28",
    "6/None": "e9c92a3dab67ec6d",
    "7/manual": "40b1ec103247e205",
    "7/electric": "2a4bd36b9c0379f2",
    "7/None": "f2c72cbc500e32a4",
    "8/arm_folded": "6624bc986f847711",
    "8/arm_up": "8e9755d5bfd352d5",
    "8/None": "d6c224bfb8651db4",
    "9/arm_folded": "b70e58eda1bf4e4c",
    "9/arm_raised": "0182b1bff0bcf37e",
    "9/None": "fcca69283445f0fc",
    "10/bare": "ab1c5a412a8ddf94",
    "10/laser": "1a24fe1ef195d3bc",
    "10/camera": "e9efc8fb89d6948e",
    "10/None": "18ab1dba52fcdab7",
    "11/base": "ae9d8cd40c2b9de4",
    "11/tower": "c9af79b54f740af1",
    "11/None": "5d22a43eb012fa3b",
    "12/bare": "12210fa3ba0ccfe8",
    "12/laser": "febded07ac80183a",
    "12/None": "f193b9717c460011",
    "13/forks": "cd69edd39ae597c2",
    "13/platform": "bdd132ed5c0ad558",
    "13/None": "aaa68b25e827edcd",
}
PEOPLE: dict[str, str] = {
    "0/walk": "8adff93ff9efdc1a",
    "0/stand": "2c80df8fa7543ec7",
    "0/carry": "fc24016a84b0b6b2",
    "1/walk": "2c78271491587ea7",
    "1/stand": "53c061c802ffe27f",
    "1/carry": "dfd95927ddf1450a",
    "2/walk": "a5630a3e313e0501",
    "2/stand": "9fa234fd26b14b2b",
    "2/carry": "8d624e5b56177ce0",
    "3/walk": "88b122bfc169b67a",
    "3/stand": "def5958d2896ff9d",
    "3/carry": "0fc2697b71ac04fe",
    "4/walk": "d280a4b1339d5882",
    "4/stand": "439fd23d8b6df4d4",
    "4/carry": "b9a035c46d8b341f",
    "5/walk": "63d474e72df21b4f",
    "5/stand": "7ec829456c0b6701",
    "5/carry": "d325e8719b1192bf",
    "6/walk": "4d7f19abbb35b92c",
    "6/stand": "b54662ecc2558460",
    "6/carry": "1a8fa47ced56f743",
    "7/walk": "c5bcf2646c010eb3",
    "7/stand": "295379a510e81091",
    "7/carry": "ea36555e2b5bef2d",
}
CLUTTER: dict[str, str] = {
    "0.0": "062547d72819244d",
    "0.5": "03cf1f3f27de55a9",
    "1.0": "54f9c0074fe7964a",
}
HALLS: dict[str, str] = {
    "0": "35437f4422a80274",
    "1": "213a0908b10d053c",
}
SCENES: dict[str, str] = {
    "default/0": "2c28c36f8c91fd23",
    "default/1": "a02bc6e82997b212",
    "default/2": "bc580fd415e7611e",
    "default/3": "ff922055450090ac",
    "randomised/0": "aed0a676059ef97d",
    "randomised/1": "302c8d35ae6389a0",
    "randomised/2": "caf2e801f13b30ec",
    "randomised/3": "8e049f7b147eb47b",
}


@pytest.mark.parametrize(("class_id", "variant"), _variant_cases())
def test_every_variant_of_every_class_is_unchanged(class_id: int, variant: str | None) -> None:
    assert asset_digest(class_id, variant) == ASSETS[f"{class_id}/{variant}"]


@pytest.mark.parametrize("pose", POSES)
@pytest.mark.parametrize("shape", range(len(BODY_SHAPES)))
def test_every_body_shape_and_pose_is_unchanged(shape: int, pose: str) -> None:
    assert person_digest(shape, pose) == PEOPLE[f"{shape}/{pose}"]


@pytest.mark.parametrize("tall_p", (0.0, 0.5, 1.0))
def test_clutter_is_unchanged(tall_p: float) -> None:
    assert clutter_digest(tall_p) == CLUTTER[str(tall_p)]


@pytest.mark.parametrize("seed", (0, 1))
def test_hall_is_unchanged(seed: int) -> None:
    assert hall_digest(seed) == HALLS[str(seed)]


@pytest.mark.parametrize("preset", ("default", "randomised"))
@pytest.mark.parametrize("seed", (0, 1, 2, 3))
def test_scenes_are_unchanged(preset: str, seed: int) -> None:
    assert scene_digest(preset, seed) == SCENES[f"{preset}/{seed}"]


def test_digests_ignore_last_bit_differences() -> None:
    """The same geometry with every vertex a few ulps off (another CPU's sin / cos) gives
    the same digest; a 10 um change does not."""
    rng = np.random.default_rng(7)
    a = make_asset(4, np.random.default_rng(0), "frame")
    v = np.asarray(a.mesh.vertices, np.float64)
    ulps = rng.integers(-4, 5, v.shape)
    off = v + ulps * np.spacing(v)
    moved = v.copy()
    moved[0, 0] += 1e-5

    def digest(vertices: np.ndarray) -> str:
        h = hashlib.sha256()
        _feed(h, vertices, np.asarray(a.mesh.faces, np.int64))
        return _digest(h)

    assert not np.array_equal(off, v)
    assert digest(off) == digest(v)
    assert digest(moved) != digest(v)
    assert _portable(np.array([-1e-12])).tobytes() == np.array([0.0]).tobytes()


def _record() -> str:  # pragma: no cover - run by hand to (re)write the tables above
    lines = ["ASSETS: dict[str, str] = {"]
    lines += [f'    "{c}/{v}": "{asset_digest(c, v)}",' for c, v in _variant_cases()]
    lines += ["}", "PEOPLE: dict[str, str] = {"]
    lines += [
        f'    "{s}/{p}": "{person_digest(s, p)}",' for s in range(len(BODY_SHAPES)) for p in POSES
    ]
    lines += ["}", "CLUTTER: dict[str, str] = {"]
    lines += [f'    "{t}": "{clutter_digest(t)}",' for t in (0.0, 0.5, 1.0)]
    lines += ["}", "HALLS: dict[str, str] = {"]
    lines += [f'    "{s}": "{hall_digest(s)}",' for s in (0, 1)]
    lines += ["}", "SCENES: dict[str, str] = {"]
    lines += [
        f'    "{p}/{s}": "{scene_digest(p, s)}",'
        for p in ("default", "randomised")
        for s in (0, 1, 2, 3)
    ]
    lines += ["}"]
    return "\n".join(lines)


if __name__ == "__main__":  # pragma: no cover
    print(_record())
