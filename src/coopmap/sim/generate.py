"""The dataset generator behind ``coopmap generate``.

One sample = sample a scene -> scan it -> label it -> write four files. Every sample is a
pure function of ``(seed, split, index)``, so the output is byte-identical whatever the
number of workers or shards (on one kind of CPU: numpy's SIMD sin / cos may differ in the
last bit on another), and a run can be resumed (samples whose four files exist are
skipped; each file is written to a temporary name and renamed).

Seeds (numpy ``SeedSequence``, entropy = ``seed``):

* sample ``index`` of split ``s``: ``spawn_key = (s, 0, index)``;
* hall layout ``k`` of split ``s``: ``spawn_key = (s, 1, k)``; each sample picks one of
  ``scene.hall.layouts`` layouts of its own split.

Train, val and test therefore never share a scene, nor a hall layout: their random
streams differ in the split code (train 0, val 1, test 2). This is how "test scenes
disjoint from training scenes" is met.
"""

from __future__ import annotations

import json
import multiprocessing as mp
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import Field

from coopmap import __version__
from coopmap.bev.geometry import BEVGeometry
from coopmap.classes import CLASS_NAMES, NUM_CLASSES
from coopmap.config import StrictModel, load_config, preset_path
from coopmap.dataset import Sample, atomic_write_bytes, read_label_file, sample_paths, write_sample
from coopmap.errors import DatasetError
from coopmap.sim.labels import MIN_CELLS, SampleLabels, make_labels
from coopmap.sim.lidar import LidarProfile, ScanEffects, lidar_profile
from coopmap.sim.scene import Scene, SceneConfig, sample_scene

__all__ = [
    "GENERATOR_VERSION",
    "SPLITS",
    "SPLIT_RATIOS",
    "GeneratorConfig",
    "SampleResult",
    "generate_dataset",
    "load_generator_config",
    "make_sample",
    "sample_seed",
    "split_counts",
    "survey",
]

GENERATOR_VERSION = "1.0"
SPLITS: tuple[str, ...] = ("train", "val", "test")
SPLIT_RATIOS: tuple[float, ...] = (0.7552, 0.0593, 0.189)
"""The paper's train / val / test fractions."""


class GeneratorConfig(StrictModel):
    """Everything a generated sample depends on (preset ``configs/sim/default.yaml``)."""

    scene: SceneConfig = Field(default_factory=lambda: SceneConfig())
    lidar: str | LidarProfile = "xt32"
    """A preset name of :data:`coopmap.sim.lidar.LIDAR_PRESETS` or an inline profile."""
    lidar_mix: dict[str, float] = Field(default_factory=dict)
    """Preset name -> weight: each sample draws its sensor from these (empty: ``lidar``)."""
    effects: ScanEffects = Field(default_factory=lambda: ScanEffects())
    """Mixed edge pixels, dark-surface misses, intensity calibration (off by default)."""
    geometry: BEVGeometry = Field(default_factory=lambda: BEVGeometry())
    min_cells: int = Field(default=MIN_CELLS, ge=0)

    def profile(self) -> LidarProfile:
        return self.lidar if isinstance(self.lidar, LidarProfile) else lidar_profile(self.lidar)

    def draw_profile(self, rng: np.random.Generator) -> LidarProfile:
        """The sample's sensor: one of ``lidar_mix`` by weight, or :meth:`profile`."""
        if not self.lidar_mix:
            return self.profile()
        names = sorted(self.lidar_mix)
        w = np.array([self.lidar_mix[n] for n in names], dtype=np.float64)
        if (w < 0).any() or w.sum() <= 0:
            raise DatasetError(
                f"lidar_mix weights must be >= 0 with a positive sum: {self.lidar_mix}"
            )
        return lidar_profile(names[int(rng.choice(len(names), p=w / w.sum()))])


def load_generator_config(path: str | Path | None = None) -> GeneratorConfig:
    """The generator configuration in ``path``: a YAML file or a sim preset name
    (``default``, ``randomised``); default: the ``default`` preset."""
    if path is None:
        return load_config(GeneratorConfig, preset_path("default", "sim"))
    p = Path(path)
    if not p.is_file() and p.suffix == "" and "/" not in str(path):
        p = preset_path(str(path), "sim")
    return load_config(GeneratorConfig, p)


def split_counts(num: int) -> dict[str, int]:
    """Divide ``num`` samples by the paper's ratios: train and val rounded, test the rest.

    The paper's percentages add up to 100.35 %; its 10,593 samples give 8000 / 628 / 1965,
    which is what this returns for ``num = 10593``.
    """
    train = round(num * SPLIT_RATIOS[0])
    val = min(round(num * SPLIT_RATIOS[1]), num - train)
    return {"train": train, "val": val, "test": num - train - val}


def sample_seed(seed: int, split: str, index: int, kind: int = 0) -> np.random.SeedSequence:
    """The seed sequence of sample (kind 0) or hall layout (kind 1) ``index`` of ``split``."""
    return np.random.SeedSequence(int(seed), spawn_key=(SPLITS.index(split), kind, int(index)))


@dataclass
class SampleResult:
    """One generated sample and its ground truth."""

    name: str
    scene: Scene
    points: np.ndarray
    point_ids: np.ndarray
    labels: SampleLabels
    randomised_mount: bool = False

    def to_sample(self) -> Sample:
        floor = self.scene.floor_pose() if self.randomised_mount else None
        return Sample(
            self.name,
            self.points,
            self.labels.boxes,
            self.labels.seg,
            self.labels.instances,
            floor,
        )


def make_sample(
    cfg: GeneratorConfig, seed: int, split: str, index: int, nthreads: int = 0
) -> SampleResult:
    """Generate sample ``index`` of ``split``: scene, scan, labels (nothing is written).

    ``nthreads`` (ray-casting threads, 0 = all cores) changes the speed, never the result.
    """
    rng = np.random.default_rng(sample_seed(seed, split, index))
    layout = int(rng.integers(cfg.scene.hall.layouts))
    hall_seed = int(sample_seed(seed, split, layout, kind=1).generate_state(1)[0])
    scene = sample_scene(cfg.scene, rng, hall_seed=hall_seed)
    profile = cfg.draw_profile(rng)
    effects = cfg.effects if cfg.effects.active else None
    points, ids = scene.raycaster(nthreads).scan(scene.sensor_pose(), profile, rng, effects)
    labels = make_labels(scene, points, ids, cfg.geometry, cfg.min_cells, nthreads)
    return SampleResult(
        f"{index:06d}", scene, points, ids, labels, randomised_mount=cfg.scene.mount.random
    )


def _is_complete(split_dir: Path, name: str) -> bool:
    # the label file is written last; the calib file exists only for randomised mounts
    paths = sample_paths(split_dir, name)
    return all(p.is_file() for k, p in paths.items() if k != "calib")


# worker state: set once per process by the pool initialiser
_WORKER: dict[str, Any] = {}


def _init_worker(cfg_json: str, seed: int, out: str, nthreads: int = 0) -> None:
    _WORKER.update(
        cfg=GeneratorConfig.model_validate_json(cfg_json),
        seed=seed,
        out=Path(out),
        nthreads=nthreads,
    )


def _work(task: tuple[str, int]) -> tuple[str, np.ndarray]:
    """Generate and write sample ``(split, index)``; return the split and its (14,) box counts."""
    split, index = task
    cfg, out = _WORKER["cfg"], _WORKER["out"]
    res = make_sample(cfg, _WORKER["seed"], split, index, _WORKER["nthreads"])
    write_sample(out / split, res.name, res.to_sample())
    return split, np.bincount(res.labels.boxes.cls, minlength=NUM_CLASSES)


def _count(task: tuple[str, int]) -> np.ndarray:
    """Generate sample ``(split, index)`` without writing; return its (14,) box counts."""
    res = make_sample(_WORKER["cfg"], _WORKER["seed"], *task, _WORKER["nthreads"])
    return np.bincount(res.labels.boxes.cls, minlength=NUM_CLASSES)


def _pool(workers: int, init: tuple[Any, ...]) -> Any:
    """A process pool whose workers have the simulator imported and ``init`` applied."""
    ctx: Any
    if "forkserver" in mp.get_all_start_methods():
        ctx = mp.get_context("forkserver")
        ctx.set_forkserver_preload(["coopmap.sim.generate", "coopmap.sim.assets", "open3d"])
    else:
        ctx = mp.get_context("spawn")
    return ctx.Pool(workers, initializer=_init_worker, initargs=init)


def survey(
    cfg: GeneratorConfig, seed: int, split: str, indices: Sequence[int], workers: int = 1
) -> np.ndarray:
    """(len(indices), 14) int64 label boxes per class of each sample; nothing is written.

    The samples are the ones ``coopmap generate`` would write (for class-balance checks).
    """
    tasks = [(split, int(i)) for i in indices]
    init = (cfg.model_dump_json(), seed, ".", 1 if workers > 1 else 0)
    if workers <= 1:
        _init_worker(*init)
        rows = list(map(_count, tasks))
    else:
        with _pool(workers, init) as pool:
            rows = pool.map(_count, tasks, chunksize=8)
    return np.array(rows, dtype=np.int64).reshape(-1, NUM_CLASSES)


def _meta(
    cfg: GeneratorConfig, seed: int, split: str, num: int, split_dir: Path | None
) -> dict[str, Any]:
    meta: dict[str, Any] = {
        "layout": "coopmap",
        "generator": "coopmap.sim.generate",
        "generator_version": GENERATOR_VERSION,
        "coopmap_version": __version__,
        "split": split,
        "split_code": SPLITS.index(split),
        "seed": int(seed),
        "num_samples": int(num),
        "seeding": "SeedSequence(seed, spawn_key=(split_code, 0, index)); hall layout k: (split_code, 1, k)",
        "config": cfg.model_dump(mode="json"),
        "lidar": cfg.profile().model_dump(mode="json"),
        "geometry": cfg.geometry.model_dump(mode="json"),
        "classes": list(CLASS_NAMES),
        "complete": False,
    }
    if split_dir is not None:
        boxes = np.zeros(NUM_CLASSES, np.int64)
        samples = np.zeros(NUM_CLASSES, np.int64)
        names = [f"{i:06d}" for i in range(num) if _is_complete(split_dir, f"{i:06d}")]
        for n in names:
            cls = read_label_file(sample_paths(split_dir, n)["label"]).cls
            boxes += np.bincount(cls, minlength=NUM_CLASSES)
            samples += np.bincount(np.unique(cls), minlength=NUM_CLASSES)
        meta["samples_written"] = len(names)
        meta["complete"] = len(names) == num
        meta["class_boxes"] = dict(zip(CLASS_NAMES, boxes.tolist(), strict=True))
        meta["class_samples"] = dict(zip(CLASS_NAMES, samples.tolist(), strict=True))
    return meta


def _write_meta(split_dir: Path, meta: dict[str, Any]) -> None:
    atomic_write_bytes(
        split_dir / "meta.json", (json.dumps(meta, indent=2, sort_keys=True) + "\n").encode()
    )


def shard_indices(num: int, shard: tuple[int, int] = (0, 1)) -> list[int]:
    """Indices ``i < num`` with ``i % n == k`` for ``shard = (k, n)``."""
    k, n = shard
    if not (n > 0 and 0 <= k < n):
        raise DatasetError(f"shard {k}/{n} is invalid; expected I/N with 0 <= I < N")
    return list(range(k, num, n))


def _start_split(out: Path, split: str, num: int, seed: int, cfg: GeneratorConfig) -> Path:
    """Create ``out/split`` with its meta.json, or check that a resumed run matches it.

    A larger ``num`` with the same seed, config and generator grows the split: sample ``i``
    depends only on (seed, split, i), so the samples already written stay valid and only
    ``old_num .. num - 1`` are added. A smaller ``num`` is refused (it would leave samples
    on disk that the meta.json no longer counts).
    """
    split_dir = out / split
    split_dir.mkdir(parents=True, exist_ok=True)
    meta_path = split_dir / "meta.json"
    fresh = _meta(cfg, seed, split, num, None)
    if meta_path.is_file():
        try:
            old = json.loads(meta_path.read_text())
        except json.JSONDecodeError as err:
            raise DatasetError(f"{meta_path} is not valid JSON: {err}") from None
        for key in ("seed", "config", "generator_version"):
            if old.get(key) != fresh[key]:
                raise DatasetError(
                    f"{meta_path} was generated with {key}={old.get(key)!r}, this run has "
                    f"{fresh[key]!r}; use another --out, or the same arguments to resume"
                )
        old_num = old.get("num_samples")
        if not isinstance(old_num, int) or old_num > num:
            raise DatasetError(
                f"{meta_path} holds num_samples={old_num!r}, this run asks for {num}; a split "
                "can be resumed or grown (a larger --num), not shrunk: use another --out"
            )
        if old_num < num:
            _write_meta(split_dir, {**old, "num_samples": num, "complete": False})
    else:
        _write_meta(split_dir, fresh)
    return split_dir


Progress = Callable[[Iterator[tuple[str, np.ndarray]], int], Iterator[tuple[str, np.ndarray]]]


def generate_dataset(
    out: str | Path,
    counts: dict[str, int],
    seed: int,
    cfg: GeneratorConfig,
    workers: int = 1,
    shard: tuple[int, int] = (0, 1),
    progress: Progress | None = None,
) -> dict[str, dict[str, Any]]:
    """Generate (or resume) ``counts[split]`` samples of each split under ``out/<split>``.

    Args:
        out: dataset root.
        counts: samples per split, e.g. :func:`split_counts` (names 000000 .. n-1).
        seed: the dataset seed.
        cfg: generator configuration.
        workers: processes (1 = in this process); one pool serves every split.
        shard: ``(k, n)``: only indices with ``index % n == k`` (of every split).
        progress: wraps the iterator of finished samples (e.g. tqdm).

    Returns:
        split -> its meta.json content (class counts over every complete sample on disk).
    """
    out = Path(out)
    for split in counts:
        if split not in SPLITS:
            raise DatasetError(f"unknown split {split!r}; expected one of {SPLITS}")
    dirs = {split: _start_split(out, split, n, seed, cfg) for split, n in counts.items() if n > 0}
    todo = [
        (split, i)
        for split, d in dirs.items()
        for i in shard_indices(counts[split], shard)
        if not _is_complete(d, f"{i:06d}")
    ]
    init = (cfg.model_dump_json(), seed, str(out), 1 if workers > 1 else 0)
    if workers <= 1 or len(todo) <= 1:
        _init_worker(*init)
        _consume(map(_work, todo), len(todo), progress)
    else:
        with _pool(workers, init) as pool:
            _consume(pool.imap_unordered(_work, todo, chunksize=2), len(todo), progress)
    metas = {}
    for split, d in dirs.items():
        metas[split] = _meta(cfg, seed, split, counts[split], d)
        _write_meta(d, metas[split])
    return metas


def _consume(it: Iterator[tuple[str, np.ndarray]], total: int, progress: Progress | None) -> None:
    for _ in progress(it, total) if progress else it:
        pass


def parse_shard(text: str | None) -> tuple[int, int]:
    """Parse ``"I/N"`` (e.g. ``"0/4"``) into ``(I, N)``."""
    if not text:
        return (0, 1)
    try:
        k, n = (int(v) for v in text.split("/"))
    except ValueError:
        raise DatasetError(f"--shard must look like I/N (e.g. 0/4), got {text!r}") from None
    shard_indices(0, (k, n))
    return (k, n)


def plan(num: int, split: str | None) -> dict[str, int]:
    """Samples per split: all ``num`` in ``split``, or divided by the paper's ratios."""
    if split is None:
        return split_counts(num)
    if split not in SPLITS:
        raise DatasetError(f"unknown split {split!r}; expected one of {', '.join(SPLITS)}")
    return {split: num}


def class_table_rows(metas: Sequence[dict[str, Any]]) -> list[tuple[str, list[int], list[int]]]:
    """Per class: name, boxes per split, samples per split (for the CLI's table)."""
    return [
        (
            name,
            [int(m.get("class_boxes", {}).get(name, 0)) for m in metas],
            [int(m.get("class_samples", {}).get(name, 0)) for m in metas],
        )
        for name in CLASS_NAMES
    ]
