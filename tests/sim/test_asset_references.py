"""Bit-for-bit references of the procedural assets and the scene sampler.

The generated datasets and the trained models depend on every random draw of the
simulator, so a refactor of ``coopmap.sim`` must leave each mesh, material and the state
of the random stream exactly as they were. Each digest below is a SHA-256 (first 16 hex
digits) over the name, class id, dims, vertices (float64), faces (int64), face
reflectivity (float32) and the generator's next draw after building, of every variant of
every class for three seeds (and of clutter, hall and whole scenes). The references were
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
            arr = np.ascontiguousarray(a)
            h.update(str(arr.dtype).encode() + str(arr.shape).encode())
            h.update(arr.tobytes())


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
    "0/walk": "32d9ae335dce6931",
    "0/stand": "402e75290e82333f",
    "0/carry": "4c48b4b0eaa67e91",
    "0/None": "d5f7419de6545af9",
    "1/round": "0628ab7de364bf74",
    "1/square": "22d06e1297aaa560",
    "1/pedal": "a622896cc62ce770",
    "1/None": "8b3ca82da7e307e7",
    "2/office_armrests": "0ff10c03dc651f4a",
    "2/office_plain": "c436e660b7e5c960",
    "2/office_highback": "19bfbb4eae261d62",
    "2/None": "96aa59ee99d827c6",
    "3/carton": "ecdbbd32b88bf2ae",
    "3/stacked": "b780a098965592c6",
    "3/wrapped": "7476b609ab565571",
    "3/crate": "d481cd2919f703b8",
    "3/None": "440b0ed217f47719",
    "4/four_legs": "e759f45b49e89d77",
    "4/frame": "955f8ba5ec462685",
    "4/workbench": "ae09c82f4ba8175f",
    "4/None": "5a08d4ce4a1abbea",
    "5/wheelie": "eab3cce55fdc3215",
    "5/round_tall": "c08cfca4cbd46864",
    "5/sorting": "5f7104e2a240a0b4",
    "5/None": "c98b652e31b22fdb",
    "6/shelf": "06be1a68bd906839",
    "6/platform": "df62d50ce690cdcf",
    "6/cage": "812fb73c34dc4cae",
    "6/None": "bf120f39acf86f5d",
    "7/manual": "b05481c595b48c7d",
    "7/electric": "5294b18122ec7978",
    "7/None": "9520a20bb5d1f40e",
    "8/arm_folded": "5cc130c2274bb75c",
    "8/arm_up": "cb91f8e25ad3fda1",
    "8/None": "fd0d95183b17e93d",
    "9/arm_folded": "63aced23ea1a42ef",
    "9/arm_raised": "6a93e459df095197",
    "9/None": "0ba8b9b0f19d2137",
    "10/bare": "989644b820f36c1d",
    "10/laser": "ebe760e3842553a7",
    "10/camera": "d0cac76b050027b8",
    "10/None": "1b458511ec3a626f",
    "11/base": "9c69edfd70b9641a",
    "11/tower": "ad0fa350e847ffcc",
    "11/None": "0289cdcfcb50a0cc",
    "12/bare": "e347477f9a86b4ae",
    "12/laser": "2d63372913fb9a8e",
    "12/None": "c670dee0190f3f95",
    "13/forks": "acc31e7064b0f924",
    "13/platform": "262c6bdc30ad51da",
    "13/None": "0849b5a4a2dc013c",
}
PEOPLE: dict[str, str] = {
    "0/walk": "05903e368a104173",
    "0/stand": "13a38bc42384ecd6",
    "0/carry": "56b721b28a61333e",
    "1/walk": "ebc06109914c5fe4",
    "1/stand": "6055dc998de93da9",
    "1/carry": "9ea5b51534d6cded",
    "2/walk": "19dfa12f158edf0e",
    "2/stand": "8e17f69cb6747a47",
    "2/carry": "127fca8f4bab506d",
    "3/walk": "edceb51402e2470e",
    "3/stand": "509a2c63918a4b6b",
    "3/carry": "6765f81c515df17d",
    "4/walk": "9876dce6c87de3a5",
    "4/stand": "eb8db435731d70e9",
    "4/carry": "2c503a058999d204",
    "5/walk": "9ab240f027d8a649",
    "5/stand": "142cfed6456bcb80",
    "5/carry": "abf57bd324c86fff",
    "6/walk": "5a6ef8884891bbfd",
    "6/stand": "4ac47b617d62bf48",
    "6/carry": "14c5a2414e89a69d",
    "7/walk": "83962ae506e64418",
    "7/stand": "86eeb71abe5f534c",
    "7/carry": "1a19aaf3a298e5fa",
}
CLUTTER: dict[str, str] = {
    "0.0": "3cd1624fbaf9a413",
    "0.5": "df3797eaf61192e7",
    "1.0": "fa60c3dd443f1359",
}
HALLS: dict[str, str] = {
    "0": "009f3079eef27445",
    "1": "c27c6cb47932fef4",
}
SCENES: dict[str, str] = {
    "default/0": "b570a18d82b6879c",
    "default/1": "5d3bf459384ef533",
    "default/2": "375efe52f9e532d7",
    "default/3": "8581b6856abac14d",
    "randomised/0": "c2aac050690bd925",
    "randomised/1": "c12d65121b48ad40",
    "randomised/2": "3ef2f8360eb92d66",
    "randomised/3": "4e69c2ed198119ba",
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
