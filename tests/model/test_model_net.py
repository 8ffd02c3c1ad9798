"""CoopNet: parameter counts, output shapes, init, bad input."""

from __future__ import annotations

import pytest
import torch

from coopmap.bev.geometry import BEVGeometry
from coopmap.errors import ConfigError, ModelError
from coopmap.model import OUTPUT_NAMES, build_model, load_model_config
from coopmap.model.heads import HEATMAP_BIAS

torch.set_num_threads(1)  # 2 threads on a loaded 2-core machine spin badly

SMALL = BEVGeometry(rows=64, cols=64)


@pytest.fixture(scope="module")
def paper_model() -> torch.nn.Module:
    return build_model("paper")


def test_paper_parameter_count_and_split(paper_model) -> None:
    split = paper_model.parameter_split()
    assert split == {
        "backbone": 23_508_032,
        "fusion": 4_130_560,
        "heads": 5_166_210,
        "segmentation": 12_407_761,
        "total": 45_212_563,
    }
    assert sum(p.numel() for p in paper_model.parameters()) == 45_212_563


def test_paper_uses_torchvision_resnet50(paper_model) -> None:
    import torchvision

    ref = torchvision.models.resnet50(weights=None)
    ref_shapes = {k: v.shape for k, v in ref.state_dict().items() if not k.startswith("fc.")}
    ours = paper_model.backbone
    assert sum(p.numel() for p in ours.parameters()) == sum(
        v.numel() for k, v in ref.named_parameters() if not k.startswith("fc.")
    )
    assert ours.layer4[0].conv3.weight.shape == ref_shapes["layer4.0.conv3.weight"]
    assert ours.channels == (256, 512, 1024, 2048)


def test_paper_output_shapes_small_input(paper_model) -> None:
    paper_model.eval()
    with torch.no_grad():
        out = paper_model(torch.rand(1, 3, 64, 64))
    expected = {"hm_cen": 14, "cen_offset": 2, "direction": 2, "z_coor": 1, "dim": 3, "seg": 15}
    assert tuple(out) == OUTPUT_NAMES
    assert {k: tuple(v.shape) for k, v in out.items()} == {
        k: (1, c, 16, 16) for k, c in expected.items()
    }


@pytest.mark.parametrize("mode", ["train", "eval"])
def test_fast_output_shapes_same_type_in_train_and_eval(mode: str) -> None:
    model = build_model("fast", geometry=BEVGeometry(rows=96, cols=128))
    model.train(mode == "train")
    out = model(torch.rand(2, 3, 96, 128))
    assert isinstance(out, dict) and tuple(out) == (*OUTPUT_NAMES, "axis")  # yaw_axis: true
    assert out["hm_cen"].shape == (2, 14, 24, 32)
    assert out["seg"].shape == (2, 15, 24, 32)
    assert all(v.dtype == torch.float32 and torch.isfinite(v).all() for v in out.values())


def test_presets_are_what_they_say() -> None:
    fast = load_model_config("fast")
    assert fast.backbone == "resnet18" and fast.geometry.shape == (320, 320)
    assert fast.output_geometry.shape == (80, 80)
    paper = load_model_config("paper")
    assert paper.backbone == "resnet50" and paper.geometry.shape == (608, 608)
    assert paper.output_geometry.shape == (152, 152)
    assert (
        paper.geometry.max_x - paper.geometry.min_x
        == fast.geometry.max_x - fast.geometry.min_x
        == 10.0
    )


def test_initialisation_as_the_authors() -> None:
    model = build_model("fast", geometry=SMALL)
    for name, levels in model.det_head.heads.items():
        for head in levels:
            final = head[2]
            if name == "hm_cen":
                assert torch.all(final.bias == HEATMAP_BIAS)
            else:
                assert torch.all(final.bias == 0)
                assert 0.0002 < final.weight.std().item() < 0.005
    out = model.eval()(torch.rand(1, 3, 64, 64))
    assert torch.sigmoid(out["hm_cen"]).mean().item() == pytest.approx(0.1, abs=0.02)


def test_wrong_channel_count_raises() -> None:
    model = build_model("fast", geometry=SMALL)
    with pytest.raises(ModelError, match=r"3 channels.*got 4"):
        model(torch.rand(1, 4, 64, 64))


def test_size_not_multiple_of_32_raises() -> None:
    model = build_model("fast", geometry=SMALL)
    with pytest.raises(ModelError, match="multiple of 32, got 64x70"):
        model(torch.rand(1, 3, 64, 70))
    with pytest.raises(ModelError, match=r"\(B, 3, H, W\)"):
        model(torch.rand(3, 64, 64))


def test_config_rejects_bad_grid_and_unknown_preset() -> None:
    with pytest.raises(ConfigError, match="multiples of 32"):
        load_model_config("fast", geometry=BEVGeometry(rows=100, cols=100))
    with pytest.raises(ConfigError, match="no model preset named 'nope'"):
        build_model("nope")
    with pytest.raises(ConfigError, match="backbone"):
        build_model("fast", backbone="vgg16")


def test_fpn_segmentation_head_shapes_and_gradient_into_the_neck() -> None:
    from coopmap.model.heads import FPNSegmentationHead

    model = build_model("fast", seg_head="fpn", geometry=SMALL)
    assert isinstance(model.seg_head, FPNSegmentationHead)
    # 1x1 (64+128 -> 64) + 3x3 + 3x3 (64 -> 64), three BNs, classifier 64 -> 15
    expected = 192 * 64 + 2 * 64 * 64 * 9 + 3 * 2 * 64 + 64 * 15 + 15
    assert model.parameter_split()["segmentation"] == expected
    out = model(torch.randn(2, 3, 64, 64))
    assert out["seg"].shape == (2, 15, 16, 16)
    out["seg"].sum().backward()
    assert model.neck.fuse3.weight.grad is not None  # the head trains the shared pyramid
    assert model.backbone.layer4[0].conv1.weight.grad is not None


def test_fcn8_is_the_paper_head_and_fpn_the_fast_presets() -> None:
    from coopmap.model.config import ModelConfig
    from coopmap.model.heads import FPNSegmentationHead, SegmentationHead

    assert ModelConfig().seg_head == "fcn8"  # a config without the key: the authors' head
    assert load_model_config("paper").seg_head == "fcn8"
    assert isinstance(build_model("fast", geometry=SMALL).seg_head, FPNSegmentationHead)
    assert isinstance(
        build_model("fast", geometry=SMALL, seg_head="fcn8").seg_head, SegmentationHead
    )


def test_warm_start_keeps_the_body_and_starts_another_seg_head_fresh() -> None:
    from coopmap.train.loop import warm_start

    old = build_model("fast", seg_head="fcn8", geometry=SMALL)
    new = build_model("fast", seg_head="fpn", geometry=SMALL)
    fresh = warm_start(new, old.state_dict())
    assert fresh == len([k for k in new.state_dict() if k.startswith("seg_head.")])
    w = "backbone.layer1.0.conv1.weight"
    assert torch.equal(new.state_dict()[w], old.state_dict()[w])
    same = build_model("fast", seg_head="fcn8", geometry=SMALL)
    assert warm_start(same, old.state_dict()) == 0
    assert torch.equal(
        same.state_dict()["seg_head.up2.weight"], old.state_dict()["seg_head.up2.weight"]
    )
    other = build_model("fast", seg_head="fcn8", geometry=SMALL, head_channels=16)
    assert warm_start(other, old.state_dict()) is None  # detection heads reshaped


def test_yaw_axis_model_adds_one_output_and_warm_starts_from_one_without() -> None:
    from coopmap.train.loop import warm_start

    old = build_model("fast", geometry=SMALL, yaw_axis=False)
    new = build_model("fast", geometry=SMALL, yaw_axis=True)
    assert new.output_names == (*OUTPUT_NAMES, "axis") and old.output_names == OUTPUT_NAMES
    with torch.no_grad():
        out = new.eval()(torch.rand(1, 3, 64, 64))
    assert tuple(out) == new.output_names and out["axis"].shape == (1, 2, 16, 16)
    axis = [k for k in new.state_dict() if k.startswith("det_head.heads.axis.")]
    readout = [k for k in axis if k.split(".")[4] == "2"]  # the 1x1 convs
    assert warm_start(new, old.state_dict()) == len(readout)
    got, ref = new.state_dict(), old.state_dict()
    for k in axis:
        if k not in readout:  # the 3x3 convs start from the direction head's
            assert torch.equal(got[k], ref[k.replace(".axis.", ".direction.")]), k
    w = "det_head.heads.dim.1.2.weight"
    assert torch.equal(got[w], ref[w])
    again = build_model("fast", geometry=SMALL, yaw_axis=True)
    assert warm_start(again, new.state_dict()) == 0
