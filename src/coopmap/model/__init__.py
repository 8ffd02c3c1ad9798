"""The multi-task BEV network (DESIGN.md §2 "Network"): build, train targets, decode, export.

``build_model(preset)`` -> :class:`CoopNet` (ResNet backbone -> keypoint FPN ->
detection heads, plus an FCN segmentation head); :func:`encode_targets` and
:class:`CoopLoss` for training; :func:`decode` from outputs to boxes and class maps;
:func:`save_checkpoint` / :func:`load_checkpoint` for one self-describing file;
:func:`export_onnx` / :class:`OnnxModel` for deployment outside PyTorch.
"""

from coopmap.model.checkpoint import default_weights_path, load_checkpoint, save_checkpoint
from coopmap.model.config import LossWeights, ModelConfig, load_model_config
from coopmap.model.decode import decode, decode_tensors, fuse_class_map
from coopmap.model.export import OnnxModel, export_onnx, quantize_onnx
from coopmap.model.losses import CoopLoss, balanced_l1_loss, focal_loss, lovasz_softmax
from coopmap.model.net import OUTPUT_NAMES, CoopNet, build_model, build_model_from_config
from coopmap.model.targets import IGNORE_INDEX, collate_targets, encode_targets

__all__ = [
    "IGNORE_INDEX",
    "OUTPUT_NAMES",
    "CoopLoss",
    "CoopNet",
    "LossWeights",
    "ModelConfig",
    "OnnxModel",
    "balanced_l1_loss",
    "build_model",
    "build_model_from_config",
    "collate_targets",
    "decode",
    "decode_tensors",
    "default_weights_path",
    "encode_targets",
    "export_onnx",
    "focal_loss",
    "fuse_class_map",
    "load_checkpoint",
    "load_model_config",
    "lovasz_softmax",
    "quantize_onnx",
    "save_checkpoint",
]
