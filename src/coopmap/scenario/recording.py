"""Recorded detections: run a detection source once, fuse its output many times.

The network is most of a scenario run's time (a ``cnn`` run of ``hall_groups`` takes
about 3 minutes here, its map builder half a minute). A :class:`DetectionRecorder`
wraps any source and keeps what it returns for every scan; :meth:`~DetectionRecorder.save`
writes it to one ``.npz`` file (``coopmap map --save-detections``). A
:class:`ReplaySource` (``coopmap map --detector replay --replay FILE``) serves the same
boxes and class maps again, so that map-builder settings (``--mapping-config``) are
compared on identical detections in seconds.

A scenario's scans depend on its world (name and seed) only: the robots' reported
poses, and so ``--pose-error``, are applied after detection, and a replay of the same
scenario and seed fits both. A replay of another scenario or seed is refused.

File layout (``numpy.savez_compressed``, no pickles): ``meta`` (a JSON string:
``format``, ``scenario``, ``seed``, ``source``, ``geometry``, ``frames``), per frame
``robot`` (F,) str, ``stamp`` (F,) float64 s, ``start`` (F + 1,) int64 offsets into the
box arrays, ``class_map`` (F, H, W) uint8; per box ``cls`` (N,) int64, ``params``
(N, 7) float64 ``[x, y, z, w, l, h, yaw]`` sensor frame, ``score`` / ``yaw_conf`` (N,)
float32.
"""

from __future__ import annotations

import io
import json
from pathlib import Path
from typing import Any

import numpy as np

from coopmap.bev.geometry import BEVGeometry
from coopmap.boxes import Boxes
from coopmap.errors import ScenarioError
from coopmap.scenario.config import ScenarioConfig
from coopmap.scenario.world import RobotScan

__all__ = ["FORMAT", "DetectionRecorder", "ReplaySource", "scene_fingerprint"]

FORMAT = "coopmap-detections/1"
_KEYS = ("meta", "robot", "stamp", "start", "class_map", "cls", "params", "score", "yaw_conf")


def _key(robot: str, stamp: float) -> tuple[str, int]:
    return robot, round(stamp * 1e6)  # microseconds: exact for the 10 Hz ticks


class DetectionRecorder:
    """A detection source that passes ``source`` through and keeps every answer.

    Args:
        source: any :class:`~coopmap.scenario.DetectionSource`.
    """

    def __init__(self, source: Any) -> None:
        self.source = source
        self.name: str = source.name
        self.needs_segmentation: bool = source.needs_segmentation
        self._frames: list[tuple[str, float, Boxes, np.ndarray]] = []

    @property
    def geometry(self) -> BEVGeometry:
        return self.source.geometry  # type: ignore[no-any-return]

    def __len__(self) -> int:
        return len(self._frames)

    def detect(self, scan: RobotScan) -> tuple[Boxes, np.ndarray]:
        boxes, class_map = self.source.detect(scan)
        self._frames.append((scan.robot, float(scan.stamp), boxes, np.asarray(class_map)))
        return boxes, class_map

    def clear(self) -> None:
        """Forget the frames recorded so far (between two scenarios)."""
        self._frames = []

    def save(self, path: str | Path, scenario: str, seed: int, scene: str | None = None) -> Path:
        """Write the recorded frames of ``scenario`` (world ``seed``; ``scene``: its
        :func:`scene_fingerprint`) to ``path`` (.npz, replaced only once complete).
        Returns the path."""
        from coopmap.dataset import atomic_write_bytes

        path = Path(path)
        if not self._frames:
            raise ScenarioError(f"no detections recorded for {path}: the run had no scans")
        boxes = [b for _, _, b, _ in self._frames]
        counts = np.array([len(b) for b in boxes], np.int64)
        meta = {
            "format": FORMAT,
            "scenario": scenario,
            "seed": int(seed),
            "scene": scene,
            "source": self.name,
            "geometry": self.geometry.model_dump(),
            "frames": len(self._frames),
        }
        arrays = {
            "meta": np.array(json.dumps(meta)),
            "robot": np.array([r for r, _, _, _ in self._frames]),
            "stamp": np.array([t for _, t, _, _ in self._frames], np.float64),
            "start": np.concatenate([[0], np.cumsum(counts)]).astype(np.int64),
            "class_map": np.stack([m.astype(np.uint8) for _, _, _, m in self._frames]),
            "cls": np.concatenate([b.cls for b in boxes]).astype(np.int64),
            "params": np.concatenate([b.params for b in boxes]).reshape(-1, 7),
            "score": np.concatenate([b.score for b in boxes]).astype(np.float32),
            "yaw_conf": np.concatenate([b.yaw_conf for b in boxes]).astype(np.float32),
        }
        buf = io.BytesIO()
        np.savez_compressed(buf, **arrays)  # type: ignore[arg-type]
        atomic_write_bytes(path, buf.getvalue())
        return path


def scene_fingerprint(config: ScenarioConfig, seed: int) -> str:
    """A short hash of what a scenario's scans depend on: its hall, robots, actors and
    tick rate and the world ``seed`` (not its duration, pose error, evaluation or text),
    so that a recording is refused for an edited scenario of the same name."""
    import hashlib

    data = config.model_dump(mode="json", include={"hall", "robots", "actors", "rate_hz"})
    text = json.dumps({**data, "seed": int(seed)}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


class ReplaySource:
    """Detections recorded by a :class:`DetectionRecorder`, served again per scan.

    Args:
        path: the ``.npz`` file.
        scenario, seed: the run's scenario name and world seed; checked against the
            recording's (None: not checked).
        scene: the run's :func:`scene_fingerprint`; checked against the recording's
            where both have one.

    Raises:
        ScenarioError: the file is missing, not a recording (names the missing field),
            or of another scenario or seed; :meth:`detect` raises it for a scan that was
            not recorded (a longer run than the recording), or for a recording of another
            version of the scenario (``scene``).
    """

    name = "replay"
    needs_segmentation = False

    def __init__(
        self,
        path: str | Path,
        scenario: str | None = None,
        seed: int | None = None,
        scene: str | None = None,
    ) -> None:
        self.path = Path(path)
        if not self.path.is_file():
            raise ScenarioError(f"recorded detections {self.path} do not exist")
        try:
            with np.load(self.path, allow_pickle=False) as z:
                missing = [k for k in _KEYS if k not in z.files]
                if missing:
                    raise ScenarioError(
                        f"{self.path} is not a detection recording: no {', '.join(missing)}"
                    )
                data = {k: z[k] for k in _KEYS}
        except (OSError, ValueError) as e:
            raise ScenarioError(f"cannot read recorded detections {self.path}: {e}") from e
        self.meta: dict[str, Any] = json.loads(str(data["meta"]))
        if self.meta.get("format") != FORMAT:
            raise ScenarioError(
                f"{self.path}: format {self.meta.get('format')!r}, expected {FORMAT!r}"
            )
        for what, want in (("scenario", scenario), ("seed", seed)):
            if want is not None and self.meta[what] != want:
                raise ScenarioError(
                    f"{self.path} was recorded for scenario {self.meta['scenario']!r} "
                    f"seed {self.meta['seed']}, this run is {scenario!r} seed {seed}: "
                    "record it again with --save-detections"
                )
        recorded = self.meta.get("scene")  # (None: a recording older than the fingerprint)
        if scene is not None and recorded is not None and recorded != scene:
            raise ScenarioError(
                f"{self.path} was recorded for another version of scenario "
                f"{self.meta['scenario']!r} (its hall, robots, actors or rate changed since): "
                "record it again with --save-detections"
            )
        self._geometry = BEVGeometry(**self.meta["geometry"])
        self.recorded_by: str = self.meta["source"]
        start = data["start"]
        self._frames: dict[tuple[str, int], tuple[Boxes, np.ndarray]] = {}
        for f, (robot, stamp) in enumerate(zip(data["robot"], data["stamp"], strict=True)):
            a, b = int(start[f]), int(start[f + 1])
            boxes = Boxes(
                data["cls"][a:b],
                data["params"][a:b],
                score=data["score"][a:b],
                yaw_conf=data["yaw_conf"][a:b],
            )
            self._frames[_key(str(robot), float(stamp))] = (boxes, data["class_map"][f])
        self._last = max((t for _, t in self._frames), default=0) / 1e6

    @property
    def geometry(self) -> BEVGeometry:
        return self._geometry

    def __len__(self) -> int:
        return len(self._frames)

    def detect(self, scan: RobotScan) -> tuple[Boxes, np.ndarray]:
        hit = self._frames.get(_key(scan.robot, scan.stamp))
        if hit is None:
            raise ScenarioError(
                f"{self.path} has no detections of robot {scan.robot!r} at {scan.stamp:.3f} s "
                f"(recorded: {self.meta['scenario']!r} up to {self._last:.3f} s); "
                "record the run again with --save-detections"
            )
        boxes, class_map = hit
        return boxes, class_map.copy()
