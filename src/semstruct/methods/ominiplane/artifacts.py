"""The §7.1 query network as a model file: saved by the Chapter 7 notebook, read by ``semstruct planes``.

The file is a plain dict that ``torch.load(weights_only=True)`` rebuilds
(:func:`semstruct.core.checkpoint.load_checkpoint`): ``format``, ``config`` (the
:class:`~semstruct.methods.ominiplane.model.PlaneQueryNet` constructor arguments),
``n_semantic`` and ``use_normals`` (how its point features were built), ``cloud`` (how the
chapter built its clouds: ``pixel_stride`` and ``max_points``), ``ransac`` (the
:class:`~semstruct.methods.ominiplane.model.RansacSettings` fields of the chapter),
``trained_on`` (a sentence: the network saw synthetic procedural rooms only) and
``state_dict``.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

from semstruct.core.atomic import atomic_outputs
from semstruct.core.checkpoint import CheckpointError, checkpoint_contents, load_checkpoint
from semstruct.methods.ominiplane.model import PlaneQueryNet, RansacSettings

__all__ = ["FORMAT", "SavedQueryNet", "save_query_net", "load_query_net"]

FORMAT = "semstruct.ominiplane.query_net/1"
"""The ``format`` entry of a saved query network."""

_WHAT = "OminiPlane query network file (§7.1, written by the ch7_omniplane notebook)"


@dataclass
class SavedQueryNet:
    """A query network read back with what is needed to run it as §7.1 did.

    Attributes
    ----------
    net : PlaneQueryNet
        the network in eval mode.
    n_semantic : int
        semantic classes of its one-hot input (Eq. 7.1's s_v).
    use_normals : bool
        whether its features hold normals and n·p.
    pixel_stride : int
        every n-th pixel row and column of a frame became a point.
    max_points : int
        points kept after aggregation (Eq. 7.2).
    ransac : RansacSettings
        the detection-guided RANSAC of the chapter (Eqs. 7.4–7.6).
    trained_on : str
        what the network was trained on.
    """

    net: PlaneQueryNet
    n_semantic: int
    use_normals: bool
    pixel_stride: int
    max_points: int
    ransac: RansacSettings
    trained_on: str


def save_query_net(
    path: str | Path,
    net: PlaneQueryNet,
    *,
    n_semantic: int,
    use_normals: bool,
    pixel_stride: int,
    max_points: int,
    ransac: RansacSettings,
    trained_on: str,
) -> Path:
    """Write ``net`` and its configuration to ``path`` atomically (a failed write leaves no file).

    Parameters
    ----------
    path : str or Path
        the model file; missing parent folders are created.
    net : PlaneQueryNet
        the trained network (moved to the CPU in the file).
    n_semantic, use_normals, pixel_stride, max_points, ransac, trained_on
        as in :class:`SavedQueryNet`.

    Returns
    -------
    Path
        ``path``.
    """
    import torch

    head = net.queries
    blob = {
        "format": FORMAT,
        "config": {"in_dim": int(net.point_mlp[0].in_features), "n_queries": int(head.shape[0]), "width": int(head.shape[1])},
        "n_semantic": int(n_semantic),
        "use_normals": bool(use_normals),
        "cloud": {"pixel_stride": int(pixel_stride), "max_points": int(max_points)},
        "ransac": dataclasses.asdict(ransac),
        "trained_on": str(trained_on),
        "state_dict": {k: v.detach().cpu() for k, v in net.state_dict().items()},
    }
    path = Path(path)
    with atomic_outputs(path) as (partial,):
        torch.save(blob, partial)
    return path


def load_query_net(path: str | Path) -> SavedQueryNet:
    """Read a file of :func:`save_query_net` (``weights_only``) and rebuild the network.

    Raises
    ------
    FileNotFoundError
        naming ``path`` when it is not a file.
    CheckpointError
        naming ``path`` when it is not such a file, lacks an entry, or its weights do not
        fit its configuration.
    """
    blob = load_checkpoint(path, _WHAT, fmt=FORMAT, keys=("config", "n_semantic", "use_normals", "cloud", "ransac", "trained_on", "state_dict"))
    with checkpoint_contents(path, _WHAT):
        config = blob["config"]
        if not isinstance(config, dict) or set(config) != {"in_dim", "n_queries", "width"}:
            raise CheckpointError(f"{path} is not a {_WHAT}: its config has other fields than in_dim, n_queries, width")
        net = PlaneQueryNet(int(config["in_dim"]), int(config["n_queries"]), int(config["width"]))
        net.load_state_dict(blob["state_dict"])
        saved = SavedQueryNet(
            net=net.eval(),
            n_semantic=int(blob["n_semantic"]),
            use_normals=bool(blob["use_normals"]),
            pixel_stride=int(blob["cloud"]["pixel_stride"]),
            max_points=int(blob["cloud"]["max_points"]),
            ransac=RansacSettings(**blob["ransac"]),
            trained_on=str(blob["trained_on"]),
        )
    expected = 3 + (4 if saved.use_normals else 0) + saved.n_semantic
    if expected != int(config["in_dim"]):
        raise CheckpointError(f"{path} is not a {_WHAT}: in_dim {config['in_dim']} does not fit {saved.n_semantic} semantic classes (expected {expected})")
    return saved
