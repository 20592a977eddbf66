"""Hostile model files: every loader refuses pickled code without running it and names the file and what it expected."""

import pickle

import pytest
import torch
from hostile import TouchPayload

from semstruct.core.checkpoint import CheckpointError, load_checkpoint


def _load_cut_models(path):
    from semstruct.methods.cuts.scoring import load_cut_models

    return load_cut_models(path)


def _load_diffusion_model(path):
    from semstruct.methods.orientdream.variants import load_diffusion_model

    return load_diffusion_model(path)


def _load_segmenter(path):
    from semstruct.methods.ea3d.segmenter import load_segmenter

    return load_segmenter(path)


def _load_sam(path):
    from semstruct.methods.ea3d.sam_adapter import load_sam

    return load_sam(path, "vit_b")


def _load_mnasnet(path):
    from semstruct.nn.mnasnet import MnasNetBackbone, load_mnasnet_weights

    return load_mnasnet_weights(MnasNetBackbone(alpha=0.5), path)


def _load_uniplane_net(path):
    from semstruct.methods.uniplane.artifacts import load_uniplane_net

    return load_uniplane_net(path)


def _load_query_net(path):
    from semstruct.methods.ominiplane.artifacts import load_query_net

    return load_query_net(path)


LOADERS = {
    "cut model": _load_cut_models,
    "diffusion model": _load_diffusion_model,
    "part segmenter": _load_segmenter,
    "SAM vit_b": _load_sam,
    "MnasNet": _load_mnasnet,
    "Chapter 2 network": _load_uniplane_net,
    "OminiPlane query network": _load_query_net,
}


def _payload_file(path, marker):
    torch.save({"format": "anything", "state": TouchPayload(marker)}, path)


def _truncated_file(path, marker):
    torch.save({"w": torch.zeros(100)}, path)
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])


def _garbage_file(path, marker):
    path.write_bytes(b"\x00garbage" * 64)


def _empty_file(path, marker):
    path.write_bytes(b"")


def _plain_pickle_file(path, marker):
    path.write_bytes(pickle.dumps({"state": TouchPayload(marker)}))


def _list_file(path, marker):
    torch.save([torch.zeros(2)], path)


BAD_FILES = {
    "pickled payload": _payload_file,
    "plain pickle payload": _plain_pickle_file,
    "truncated": _truncated_file,
    "garbage": _garbage_file,
    "empty": _empty_file,
    "list": _list_file,
}


@pytest.mark.filterwarnings("ignore:Detected pickle protocol")
@pytest.mark.parametrize("kind", BAD_FILES)
@pytest.mark.parametrize("loader", LOADERS)
def test_every_loader_refuses_bad_files_naming_them(tmp_path, loader, kind):
    marker = tmp_path / "ran"
    path = tmp_path / f"{kind.replace(' ', '_')}.pt"
    BAD_FILES[kind](path, marker)
    with pytest.raises(CheckpointError) as info:
        LOADERS[loader](path)
    message = str(info.value)
    assert str(path) in message and loader in message
    assert "weights_only" not in message  # never advice to turn the protection off
    assert not marker.exists()


@pytest.mark.parametrize("loader", LOADERS)
def test_missing_file_is_named(tmp_path, loader):
    with pytest.raises(FileNotFoundError, match="nowhere.pt"):
        LOADERS[loader](tmp_path / "nowhere.pt")


@pytest.mark.parametrize(
    "blob, message",
    [
        ({"format": "semstruct-diffusion-1"}, "is not a semstruct diffusion model file: it lacks the entry 'vocabulary'"),
        ({"format": "semstruct-diffusion-1", "vocabulary": ["a"], "max_length": 4, "unet_config": {"nonsense": 1}}, "is not a semstruct diffusion model file: its contents do not fit"),
        ({"format": "other"}, "expected format 'semstruct-diffusion-1', found 'other'"),
        (
            {"format": "semstruct-diffusion-1", "vocabulary": ["a"], "max_length": 4, "unet_config": {}, "text_layers": -1, "text_heads": 0},
            "is not a semstruct diffusion model file: its contents do not fit",
        ),
    ],
)
def test_diffusion_model_with_missing_or_wrong_entries(tmp_path, blob, message):
    path = tmp_path / "model.pt"
    torch.save(blob, path)
    with pytest.raises(CheckpointError, match=message) as info:
        _load_diffusion_model(path)
    assert str(path) in str(info.value)


def test_cut_model_lacking_entries_names_them(tmp_path):
    from semstruct.methods.cuts import scoring as cut_scoring

    path = tmp_path / "cut.pt"

    torch.save({"format": cut_scoring._FORMAT, "config": {}}, path)
    with pytest.raises(CheckpointError, match=r"cut\.pt is not a cut model: it lacks \['start', 'end'\]"):
        _load_cut_models(path)


def test_load_checkpoint_reads_a_plain_state_dict(tmp_path):
    torch.save({"w": torch.ones(2)}, tmp_path / "ok.pt")
    assert torch.equal(load_checkpoint(tmp_path / "ok.pt", "state dict")["w"], torch.ones(2))
