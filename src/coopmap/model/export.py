"""ONNX export of :class:`CoopNet` and an onnxruntime model with the same call interface."""

from __future__ import annotations

import contextlib
import io
import json
import logging
import warnings
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import torch

from coopmap.config import config_from_dict
from coopmap.errors import ModelError
from coopmap.model.config import ModelConfig
from coopmap.model.net import CoopNet

__all__ = ["OnnxModel", "export_onnx", "quantize_onnx"]

CONFIG_KEY = "coopmap_model_config"
QUANT_KEY = "coopmap_quantization"


def export_onnx(model: CoopNet, path: str | Path, opset: int = 17) -> Path:
    """Export ``model`` (eval mode, float32, CPU) to ONNX with a dynamic batch axis.

    Input ``bev`` (B, 3, H, W) float32 on the model's config grid; outputs named as
    :attr:`CoopNet.output_names` (:data:`~coopmap.model.net.OUTPUT_NAMES`, then
    ``axis`` for a ``yaw_axis`` model). Uses the TorchScript-based exporter.
    """
    if opset < 17:
        raise ModelError(f"ONNX opset must be >= 17, got {opset}")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    rows, cols = model.config.geometry.shape
    was_training = model.training
    model = model.eval().float().cpu()
    dummy = torch.zeros(1, 3, rows, cols)
    names = model.output_names
    dyn = {"bev": {0: "batch"}, **{name: {0: "batch"} for name in names}}
    with torch.no_grad(), warnings.catch_warnings():
        warnings.simplefilter("ignore")  # tracer warnings about shape checks (constant grid)
        torch.onnx.export(
            _Tupled(model),
            (dummy,),
            str(path),
            input_names=["bev"],
            output_names=list(names),
            dynamic_axes=dyn,
            opset_version=opset,
            dynamo=False,
        )
    model.train(was_training)
    _add_metadata(path, model)
    return path


def _add_metadata(path: Path, model: CoopNet) -> None:
    """Store the model config (JSON) in the ONNX file, so the grid travels with it."""
    import onnx

    proto = onnx.load(str(path))
    entry = proto.metadata_props.add()
    entry.key, entry.value = CONFIG_KEY, model.config.model_dump_json()
    onnx.save(proto, str(path))


def quantize_onnx(
    src: str | Path,
    out: str | Path,
    bevs: Sequence[np.ndarray],
    float_tail: int = 4,
    percentile: float = 99.99,
) -> Path:
    """Static int8 quantisation of an exported network (onnxruntime, QDQ format).

    Weights int8 per output channel, activations uint8 with ranges from the calibration
    BEVs (the ``percentile`` of each tensor's absolute values, so a few extreme cells do
    not take the whole range). The last ``float_tail`` nodes before each output stay
    float32: the heads' final convolutions decide scores, offsets and classes, and their
    int8 rounding costs the most accuracy. The model config metadata is copied, and the
    settings are stored under ``coopmap_quantization``. ``out`` is replaced only when the
    quantisation succeeded.

    Args:
        src: an ONNX file written by :func:`export_onnx`.
        out: the int8 file to write (not ``src``).
        bevs: calibration inputs, each (3, H, W) float32 on the model's grid (a few
            dozen scans of the training distribution).

    Raises:
        ModelError: no calibration BEVs, a BEV of the wrong shape, ``out`` = ``src``, or
            a file onnxruntime cannot quantise.
    """
    import onnx
    from onnxruntime.quantization import (
        CalibrationDataReader,
        CalibrationMethod,
        QuantFormat,
        QuantType,
        quantize_static,
    )

    src, out = Path(src), Path(out)
    if src.resolve() == out.resolve():
        raise ModelError(f"quantize_onnx: out {out} would overwrite its source")
    if not len(bevs):
        raise ModelError("quantize_onnx: no calibration BEVs")
    if float_tail < 0:
        raise ModelError(f"quantize_onnx: float_tail must be >= 0, got {float_tail}")
    if not 90.0 <= percentile <= 100.0:
        raise ModelError(f"quantize_onnx: percentile must be in [90, 100], got {percentile}")
    fp32 = OnnxModel(src, threads=1)
    expected = (3, *fp32.input_shape[2:])
    for i, bev in enumerate(bevs):
        if tuple(np.shape(bev)) != expected:
            raise ModelError(
                f"quantize_onnx: calibration BEV {i} has shape {tuple(np.shape(bev))}, "
                f"the model takes {expected}"
            )
    proto = onnx.load(str(src))
    producer = {t: node for node in proto.graph.node for t in node.output}
    keep: set[str] = set()
    for output in proto.graph.output:  # walk back float_tail nodes from every output
        frontier = [output.name]
        for _ in range(float_tail):
            nodes = [producer[t] for t in frontier if t in producer]
            keep.update(n.name for n in nodes)
            frontier = [t for n in nodes for t in n.input]

    class _Reader(CalibrationDataReader):  # type: ignore[misc]
        def __init__(self) -> None:
            self._it = iter(bevs)

        def get_next(self) -> dict[str, np.ndarray] | None:
            bev = next(self._it, None)
            if bev is None:
                return None
            return {fp32.input_name: np.asarray(bev, np.float32)[None]}

    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(out.name + ".part")
    try:
        root = logging.getLogger()  # onnxruntime.quantization advises through the root logger
        level = root.level
        root.setLevel(logging.ERROR)
        try:
            with warnings.catch_warnings(), contextlib.redirect_stdout(io.StringIO()):
                warnings.simplefilter("ignore")  # (the calibrator prints its histogram setup)
                quantize_static(
                    str(src),
                    str(tmp),
                    _Reader(),
                    quant_format=QuantFormat.QDQ,
                    activation_type=QuantType.QUInt8,
                    weight_type=QuantType.QInt8,
                    per_channel=True,
                    nodes_to_exclude=sorted(keep),
                    calibrate_method=CalibrationMethod.Percentile,
                    extra_options={"CalibPercentile": percentile},
                )
        finally:
            root.setLevel(level)
        quant = onnx.load(str(tmp))
        del quant.metadata_props[:]
        for prop in proto.metadata_props:
            entry = quant.metadata_props.add()
            entry.key, entry.value = prop.key, prop.value
        entry = quant.metadata_props.add()
        entry.key = QUANT_KEY
        entry.value = json.dumps(
            {
                "format": "QDQ int8 (weights per channel) / uint8 activations",
                "calibration_bevs": len(bevs),
                "percentile": percentile,
                "float_nodes": len(keep),
            }
        )
        onnx.save(quant, str(tmp))
        tmp.replace(out)
    except ModelError:
        raise
    except Exception as err:  # onnxruntime.quantization raises plain exceptions
        raise ModelError(
            f"quantize_onnx: cannot quantise {src}: {type(err).__name__}: {err}"
        ) from None
    finally:
        tmp.unlink(missing_ok=True)
        for extra in out.parent.glob(out.name + ".part*"):
            extra.unlink(missing_ok=True)
    return out


class _Tupled(torch.nn.Module):
    """The model with a tuple output in ``output_names`` order (what the exporter needs)."""

    def __init__(self, model: CoopNet) -> None:
        super().__init__()
        self.model = model

    def forward(self, bev: torch.Tensor) -> tuple[torch.Tensor, ...]:
        out = self.model(bev)
        return tuple(out[name] for name in self.model.output_names)


class OnnxModel:
    """onnxruntime inference of an exported CoopNet (CPU).

    ``model(bev)`` with bev (B, 3, H, W) float32 returns ``{name: (B, C, h, w) float32}``
    with the same names and meaning as :meth:`CoopNet.forward`.
    """

    def __init__(self, path: str | Path, threads: int = 2, spinning: bool = False) -> None:
        """Load ``path`` for ``threads`` intra-op threads.

        ``spinning``: onnxruntime's default keeps its worker threads busy-waiting for a
        while after each run; on a 2-core machine they then compete with the decoding and
        the map builder that follow the network, so it is off unless asked for.
        """
        import onnxruntime as ort

        from coopmap.errors import file_problem

        p = Path(path)
        problem = file_problem(p)
        if problem is not None:
            raise ModelError(f"ONNX model {p} {problem}")
        if threads < 1:
            raise ModelError(f"threads must be >= 1, got {threads}")
        opts = ort.SessionOptions()
        opts.intra_op_num_threads = threads
        opts.inter_op_num_threads = 1
        opts.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
        opts.add_session_config_entry("session.intra_op.allow_spinning", "1" if spinning else "0")
        try:
            self.session = ort.InferenceSession(str(p), opts, providers=["CPUExecutionProvider"])
        except Exception as err:  # onnxruntime: InvalidProtobuf, InvalidGraph, Fail ...
            first = (str(err).strip().splitlines() or [""])[0][:200]
            raise ModelError(
                f"cannot load ONNX model {p} (damaged, truncated or not ONNX?): "
                f"{type(err).__name__}: {first}"
            ) from None
        if not self.session.get_inputs():
            raise ModelError(f"ONNX model {p} has no input")
        inp = self.session.get_inputs()[0]
        self.input_name = inp.name
        self.input_shape = tuple(inp.shape)
        self.output_names = [o.name for o in self.session.get_outputs()]
        meta = self.session.get_modelmeta().custom_metadata_map
        try:
            stored = json.loads(meta[CONFIG_KEY]) if CONFIG_KEY in meta else None
        except json.JSONDecodeError as err:
            raise ModelError(
                f"ONNX model {p}: its coopmap config metadata is not JSON: {err}"
            ) from None
        self.config: ModelConfig | None = (
            None if stored is None else config_from_dict(ModelConfig, stored, f"{p} [metadata]")
        )
        """The exported model's config (None for a file not written by :func:`export_onnx`)."""

    def __call__(self, bev: np.ndarray) -> dict[str, np.ndarray]:
        bev = np.ascontiguousarray(bev, dtype=np.float32)
        if bev.ndim != 4 or bev.shape[1] != 3:
            raise ModelError(f"BEV input must be (B, 3, H, W), got shape {bev.shape}")
        expected = self.input_shape[2:]
        if tuple(bev.shape[2:]) != tuple(expected):
            raise ModelError(
                f"this ONNX model takes {expected[0]}x{expected[1]} BEVs, got {bev.shape[2]}x{bev.shape[3]}"
            )
        values = self.session.run(self.output_names, {self.input_name: bev})
        return dict(zip(self.output_names, values, strict=True))
