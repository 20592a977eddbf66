"""Chapter 2's outputs as inputs of Chapter 3: its trained networks, its parameters, its validation rooms.

Chapter 3 compares PlanarNeRF with the Chapter 2 rows on the same rooms without retraining
anything: :func:`read_chapter2` reads the finished Chapter 2 run (``run.json``: the
parameters it ran with) and its four saved networks (``models/<name>.pt``: the
``UniPlaneConfig`` fields and the state dict), and regenerates its two validation sets from
the same seeds and settings (:func:`semstruct.data.synth.plane_fragments.validation_sets`).
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass
from pathlib import Path

from semstruct.core.checkpoint import CheckpointError, load_checkpoint
from semstruct.data.synth.plane_fragments import fragment_settings, validation_sets
from semstruct.methods.uniplane import UniPlaneConfig, UniPlaneNet
from semstruct.methods.uniplane.comparison import ChapterModels, InferenceSettings
from semstruct.types.fragments import FragmentScene, FragmentSettings

__all__ = ["MODEL_NAMES", "Chapter2Run", "load_uniplane_net", "read_chapter2"]

MODEL_NAMES = ("planarrecon", "planarrecon_std", "uniplane_nostd", "uniplane")


@dataclass
class Chapter2Run:
    """What Chapter 3 takes from Chapter 2.

    ``params`` are the Chapter 2 parameters of the run; ``val_sets`` maps ``"A"``/``"B"``
    to its first ``n_rooms`` validation rooms and ``settings`` to their generator
    settings; ``inference`` and ``threshold`` are the thresholds and F-score distance
    Chapter 2 scored with.
    """

    params: dict
    models: ChapterModels
    val_sets: dict[str, list[FragmentScene]]
    settings: dict[str, FragmentSettings]
    inference: InferenceSettings
    threshold: float


def load_uniplane_net(path: str | Path) -> UniPlaneNet:
    """A network saved by the Chapter 2 notebook (``{"config": UniPlaneConfig fields, "state_dict": …}``), in eval mode.

    Raises ``FileNotFoundError`` naming a missing file and ``ValueError`` when the file is
    not such a network or its weights do not fit its configuration.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"Chapter 2 network not found: {path} (run the ch2_uniplane stage first)")
    what = "Chapter 2 network file (a dict of 'config' with the UniPlaneConfig fields and 'state_dict')"
    blob = load_checkpoint(path, what, keys=("config", "state_dict"))
    fields = {f.name for f in dataclasses.fields(UniPlaneConfig)}
    if not isinstance(blob["config"], dict) or set(blob["config"]) != fields:
        raise CheckpointError(f"{path} is not a {what}: its config has other fields")
    net = UniPlaneNet(UniPlaneConfig(**blob["config"]))
    try:
        net.load_state_dict(blob["state_dict"])
    except RuntimeError as err:
        raise CheckpointError(f"{path}: weights do not match the stored configuration: {err}") from err
    return net.eval()


def read_chapter2(folder: str | Path, n_rooms: int) -> Chapter2Run:
    """Networks, parameters and the first ``n_rooms`` rooms of each validation set of the Chapter 2 run in ``folder``.

    Raises ``FileNotFoundError`` when ``folder`` holds no finished run (no ``run.json``) and
    ``ValueError`` when ``n_rooms`` exceeds the rooms Chapter 2 validated on.
    """
    folder = Path(folder)
    run_file = folder / "run.json"
    if not run_file.is_file():
        raise FileNotFoundError(f"no finished Chapter 2 run in {folder}: {run_file} is missing (run the ch2_uniplane stage first)")
    params = json.loads(run_file.read_text())["params"]
    if n_rooms > params["n_val_rooms"]:
        raise ValueError(f"n_rooms = {n_rooms} exceeds the {params['n_val_rooms']} validation rooms per set of the Chapter 2 run in {folder}")
    models = ChapterModels(*(load_uniplane_net(folder / "models" / f"{name}.pt") for name in MODEL_NAMES))
    base, set_b = fragment_settings(
        width=params["width"], height=params["height"], voxel_size=params["voxel_size"], label_cutoff=params["label_cutoff"],
        max_fragments=params["max_fragments"], val_b_shape=params["val_b_shape"], val_b_furniture=params["val_b_furniture"],
    )
    inference = InferenceSettings(
        occupancy_threshold=params["occupancy_threshold"], class_threshold=params["class_threshold"],
        mask_threshold=params["mask_threshold"], ransac_threshold=params["ransac_threshold"],
        sweep_depths=params["sweep_depths"], plane_params=params["plane_params"],
    )
    return Chapter2Run(
        params, models, validation_sets(params["seed"], n_rooms, base, set_b), {"A": base, "B": set_b}, inference, params["geometry_threshold"]
    )
