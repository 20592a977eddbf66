import pytest
import torch

from semstruct.nn.mnasnet import MnasNetBackbone, load_mnasnet_weights, mnasnet_depths


def _torchvision_state(alpha: float) -> dict:
    """A state dict in torchvision's MNASNet key layout: all 17 ``layers`` entries plus a classifier."""
    full = MnasNetBackbone(alpha, stride=16).state_dict()
    state = {k: torch.randn(v.shape) if v.is_floating_point() else v for k, v in full.items() if k.startswith("layers.")}
    state["layers.14.weight"] = torch.randn(1280, mnasnet_depths(alpha)[7], 1, 1)
    state["classifier.1.weight"] = torch.randn(1000, 1280)
    state["classifier.1.bias"] = torch.randn(1000)
    return state


def test_output_shape_stride_4_and_8():
    x = torch.randn(2, 3, 60, 80)
    assert MnasNetBackbone(0.5, out_channels=16)(x).shape == (2, 16, 15, 20)
    assert MnasNetBackbone(1.0, out_channels=8, stride=8)(x).shape == (2, 8, 8, 10)


def test_depths_match_torchvision():
    assert mnasnet_depths(1.0) == [32, 16, 24, 40, 80, 96, 192, 320]
    assert mnasnet_depths(0.5) == [16, 8, 16, 24, 40, 48, 96, 160]


def test_round_trip_ignores_classifier(tmp_path):
    state = _torchvision_state(1.0)
    path = tmp_path / "mnasnet1_0.pth"
    torch.save(state, path)
    net = load_mnasnet_weights(MnasNetBackbone(1.0), path)
    own = net.state_dict()
    assert "layers.9.0.layers.0.weight" not in own
    for key in own:
        if key.startswith("layers."):
            assert torch.equal(own[key], state[key]), key


def test_wrong_alpha_names_file_key_and_shapes(tmp_path):
    path = tmp_path / "mnasnet1_0.pth"
    torch.save(_torchvision_state(1.0), path)
    with pytest.raises(ValueError, match=r"mnasnet1_0\.pth.*layers\.0\.weight.*\(32, 3, 3, 3\).*\(16, 3, 3, 3\)"):
        load_mnasnet_weights(MnasNetBackbone(0.5), path)


def test_missing_key_and_missing_file(tmp_path):
    state = _torchvision_state(1.0)
    del state["layers.8.1.layers.3.weight"]
    path = tmp_path / "broken.pth"
    torch.save(state, path)
    with pytest.raises(ValueError, match=r"broken\.pth.*layers\.8\.1\.layers\.3\.weight"):
        load_mnasnet_weights(MnasNetBackbone(1.0), path)
    with pytest.raises(FileNotFoundError, match="nothere.pth"):
        load_mnasnet_weights(MnasNetBackbone(1.0), tmp_path / "nothere.pth")
