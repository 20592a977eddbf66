"""Chapter 3 PlanarNeRF: the parameter schema of ``notebooks/ch3_planarnerf.ipynb`` and the builders of its settings."""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from typing import TYPE_CHECKING, Annotated, Any, Literal

from pydantic import Field, field_validator

from semstruct.chapters.real_scene_params import RealSceneDir
from semstruct.chapters.schema import ChapterParams, Probability

if TYPE_CHECKING:
    import pandas as pd

    from semstruct.methods.planarnerf.field import PlanarNeRFConfig
    from semstruct.methods.planarnerf.online import OnlineSettings
    from semstruct.methods.planarnerf.plane_fitting import FitterParams
    from semstruct.methods.planarnerf.tracking import TrackingSettings

__all__ = ["FITTER_PARAMETERS", "AblationSweep", "Ch3PlanarnerfParams", "field_config", "fitter_params", "online_settings", "tracking_settings"]


FITTER_PARAMETERS = ("n_min", "epsilon", "epsilon_cluster", "tau_n", "p_hat")


class Ch3PlanarnerfParams(ChapterParams):
    """Chapter 3: PlanarNeRF-S/-SS online on Chapter 2's validation rooms, its ablations and two scenes from other layouts."""

    ch2_dir: str = Field("reports/ch2_uniplane", description="finished Chapter 2 run whose rooms and networks are reused")
    n_rooms: int = Field(3, ge=1, description="rooms of each Chapter 2 validation set (Tables 3.1-3.2)")
    iterations_per_frame: int = Field(5, ge=1, description="mapping iterations per frame (Co-SLAM: 10)")
    first_frame_iterations: int = Field(20, ge=1, description="mapping iterations on the first frame (Co-SLAM: 500)")
    rays: int = Field(768, ge=16, description="M, rays sampled per iteration (paper: 768)")
    n_samples: int = Field(16, ge=2, description="uniform samples per ray, plus 11 around the depth (Co-SLAM Replica: 32)")
    keyframe_every: int = Field(5, ge=1)
    lr: float = Field(0.01, gt=0.0)
    trunc: float = Field(0.1, gt=0.0, description="SDF truncation, metres (Co-SLAM: 0.1)")
    n_planes: int = Field(48, ge=2, description="C, plane classes of the plane MLP")
    mesh_resolution: int = Field(96, ge=16, description="marching-cubes samples along the longest side of the scene box")
    similarity: Literal["raw", "corrected", "points_to_plane"] = Field("points_to_plane", description="memory-bank similarity (Eq. 3.8 default)")
    tau_dist: float = Field(0.1, gt=0.0, description="memory-bank match threshold (paper: 0.1)")
    psi: float = Field(0.999, gt=0.0, le=1.0, description="EMA coefficient of Eq. 3.9 (paper: 0.999)")
    n_min: int = Field(1, ge=1, description="fitter: minimum points of a plane (paper: 1)")
    epsilon: float = Field(0.02, gt=0.0, description="fitter: inlier distance, metres (paper: 0.02)")
    epsilon_cluster: float = Field(1.0, gt=0.0, description="fitter: connectivity distance, metres (paper: 1)")
    tau_n: Probability = Field(0.7, description="fitter: minimum normal |cos| (paper: 0.7)")
    p_hat: float = Field(0.3, gt=0.0, lt=1.0, description="fitter: probability of missing the largest plane (paper: 0.3)")
    block_plane_gradients: bool = True
    tracking: bool = Field(False, description="track poses in every run (default: GT poses; the Replica scene is always tracked)")
    tracking_iterations: int = Field(20, ge=1, description="pose steps per frame (Co-SLAM: 10 at ~1 cm/frame; our walks move ~3 cm/frame)")
    tracking_lr: float = Field(0.003, gt=0.0, description="Adam step of rotation and translation (Co-SLAM: 0.001)")
    tracking_rays: int = Field(512, ge=16, description="pixels drawn once per tracked frame (Co-SLAM: 1024)")
    tracking_samples: int = Field(16, ge=2, description="uniform samples per tracking ray, plus 11 around the depth (Co-SLAM Replica: 32)")
    ablation_rooms: int = Field(3, ge=1, description="rooms of set A the ablations run on")
    ablation_fragments: int = Field(1, ge=1, description="first 9-keyframe fragments of each ablation room used")
    ablation_similarities: list[Literal["raw", "corrected", "points_to_plane"]] = Field(default_factory=lambda: ["raw", "corrected", "points_to_plane"])
    ablation_tau_dist: list[Annotated[float, Field(gt=0.0)]] = Field(default_factory=lambda: [0.01, 0.1, 0.2, 0.3, 0.5, 0.7])
    ablation_psi: list[Annotated[float, Field(gt=0.0, le=1.0)]] = Field(default_factory=lambda: [0.6, 0.7, 0.8, 0.9, 0.99, 0.999])
    ablation_rays: list[Annotated[int, Field(ge=16)]] = Field(default_factory=lambda: [256, 512, 768, 1024, 2048, 4096])
    ablation_fitter: dict[str, list[int | float]] = Field(
        default_factory=lambda: {"n_min": [1, 10], "epsilon": [0.01, 0.05], "epsilon_cluster": [0.25, 2.0], "tau_n": [0.5, 0.9], "p_hat": [0.1, 0.6]},
        description="fitter parameter -> values tried besides the chapter's (Fig. 3.8)",
    )
    extra_frames: int = Field(40, ge=2, description="frames of each Replica / Neural RGB-D layout scene (Fig. 3.7)")
    extra_width: int = Field(96, ge=16, description="image width of those scenes")
    extra_height: int = Field(72, ge=12, description="image height of those scenes")
    progress_steps: int = Field(4, ge=1, description="time steps shown per scene in Fig. 3.1")
    real_scenes: list[RealSceneDir] = Field(default_factory=list, description="folders of real RGB-D scenes (any layout `semstruct planes` reads) for the real-scene section; default none")
    real_frames: str = Field("::1", pattern=r"^-?[0-9]*:-?[0-9]*(:-?[0-9]*)?$", description="START:STOP:STEP slice of each real scene's frames")
    real_width: int = Field(160, ge=16, description="working image width of the real scenes (pixels)")

    @field_validator("ablation_fitter")
    @classmethod
    def _fitter_keys(cls, value: dict[str, list[int | float]]) -> dict[str, list[int | float]]:
        unknown = set(value) - set(FITTER_PARAMETERS)
        if unknown:
            raise ValueError(f"unknown fitter parameters {sorted(unknown)}; allowed: {list(FITTER_PARAMETERS)}")
        return value


# Builders: the one place where a Chapter 3 parameter becomes a setting of the library.
# The library's settings classes carry no default for these fields. The method imports
# sit inside the builders so that validating parameters (config, the CLIs) loads no torch.


def fitter_params(params: Ch3PlanarnerfParams) -> FitterParams:
    """Θ of Eq. (3.6), the lightweight plane fitter, from ``n_min``, ``epsilon``, ``epsilon_cluster``, ``tau_n``, ``p_hat``."""
    from semstruct.methods.planarnerf.plane_fitting import FitterParams

    return FitterParams(**{name: getattr(params, name) for name in FITTER_PARAMETERS})


def tracking_settings(params: Ch3PlanarnerfParams) -> TrackingSettings:
    """Co-SLAM tracking of every frame after the first: ``tracking_iterations``, ``tracking_rays``,
    ``tracking_samples`` and ``tracking_lr`` (the same step for rotation and translation)."""
    from semstruct.methods.planarnerf.tracking import TrackingSettings

    return TrackingSettings(
        iterations=params.tracking_iterations,
        rays=params.tracking_rays,
        n_samples=params.tracking_samples,
        lr_rot=params.tracking_lr,
        lr_trans=params.tracking_lr,
    )


def field_config(params: Ch3PlanarnerfParams) -> PlanarNeRFConfig:
    """The neural field's hyper-parameters: ``trunc``; the architecture keeps the library's Co-SLAM values."""
    from semstruct.methods.planarnerf.field import PlanarNeRFConfig

    return PlanarNeRFConfig(trunc=params.trunc)


def online_settings(params: Ch3PlanarnerfParams, labels: Literal["supervised", "self_supervised"] = "self_supervised") -> OnlineSettings:
    """The chapter's PlanarNeRF run (PlanarNeRF-SS by default, ``labels="supervised"`` for -S).

    Poses are tracked (:func:`tracking_settings`) when ``tracking`` is on, else the GT poses are used.
    """
    from semstruct.methods.planarnerf.online import OnlineSettings

    return OnlineSettings(
        iterations_per_frame=params.iterations_per_frame,
        first_frame_iterations=params.first_frame_iterations,
        rays=params.rays,
        keyframe_every=params.keyframe_every,
        n_samples=params.n_samples,
        lr=params.lr,
        labels=labels,
        fitter=fitter_params(params),
        similarity=params.similarity,
        tau_dist=params.tau_dist,
        psi=params.psi,
        block_plane_gradients=params.block_plane_gradients,
        n_planes=params.n_planes,
        field_config=field_config(params),
        tracking=tracking_settings(params) if params.tracking else None,
        seed=params.seed,
    )


class AblationSweep:
    """§3.4.4's ablations: mean metrics over a fixed set of rooms, each distinct setting run once.

    The runs of one call are independent per-scene optimisations, dealt over the ``torchrun``
    ranks under ``semstruct train`` (:func:`~semstruct.nn.scene_spread.spread`).

    ``threshold`` is the Prec/Recall distance (m) and ``mesh_resolution`` the marching-cubes
    samples of :func:`~semstruct.methods.planarnerf.runs.run_and_score`. The per-room rows of
    every swept value stay in ``per_room[(parameter, value)]`` (one row per room), for the
    claims' paired comparisons.
    """

    def __init__(self, rooms: Sequence[Any], threshold: float, mesh_resolution: int) -> None:
        self.rooms, self.threshold, self.mesh_resolution = list(rooms), threshold, mesh_resolution
        self.scores: dict[str, pd.DataFrame] = {}
        self.per_room: dict[tuple[str, Any], pd.DataFrame] = {}

    def __call__(self, parameter: str, values: Iterable[Any], make: Callable[[Any], OnlineSettings]) -> pd.DataFrame:
        """One row per value: ``{parameter: value, **mean metrics}``; ``make(value)`` gives the settings."""
        import pandas as pd

        from semstruct.data.synth.plane_fragments import fragment_views
        from semstruct.methods.planarnerf.runs import run_and_score

        from semstruct.nn.scene_spread import spread

        values = list(values)
        settings = {value: make(value) for value in values}
        todo = list({repr(s): s for s in settings.values() if repr(s) not in self.scores}.items())
        runs = [(key, s, k) for key, s in todo for k in range(len(self.rooms))]

        def score(run: tuple[str, OnlineSettings, int]) -> dict[str, float]:
            _, s, k = run
            room = self.rooms[k]
            return run_and_score(fragment_views(room), s, room=room, threshold=self.threshold, mesh_resolution=self.mesh_resolution).row()

        rows = spread(score, runs)  # every run on its own: dealt over the torchrun ranks when there are several
        for key, _ in todo:
            self.scores[key] = pd.DataFrame([row for (k, _, _), row in zip(runs, rows) if k == key])
        out_rows = []
        for value in values:
            key = repr(settings[value])
            self.per_room[(parameter, value)] = self.scores[key]
            out_rows.append({parameter: value, **self.scores[key].mean().to_dict()})
        return pd.DataFrame(out_rows)
