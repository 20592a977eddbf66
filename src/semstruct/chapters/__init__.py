"""The chapters of the workspace: the registry of notebooks, output folders and parameter schemas.

One module per chapter notebook (:mod:`semstruct.chapters.ch3_planarnerf`, …) holds its
parameter schema and the builders that turn validated parameters into the settings of the
library (the one place a parameter's value becomes a setting); :mod:`semstruct.chapters.schema`
holds what the schemas share. Adding a chapter means adding its module and one
:class:`Chapter` entry here, its notebook under ``notebooks/``, its section in ``params.yaml``
and its stage in ``dvc.yaml``.
"""

from __future__ import annotations

from dataclasses import dataclass

from semstruct.chapters.ch2_uniplane import Ch2UniplaneParams
from semstruct.chapters.ch3_planarnerf import FITTER_PARAMETERS, Ch3PlanarnerfParams
from semstruct.chapters.ch4_orientdream import Ch4OrientdreamParams
from semstruct.chapters.ch5_ea3d import SCENE_PATTERN, Ch5Ea3dParams
from semstruct.chapters.ch6_cuts import Ch6CutsParams
from semstruct.chapters.ch7_omniplane import Ch7OminiplaneParams
from semstruct.chapters.ch7_wireframes import CORRUPTION_NAMES, Ch7WireframesParams
from semstruct.chapters.schema import ChapterParams, ExistingDir, ExistingFile, Probability

__all__ = [
    "CHAPTERS",
    "CORRUPTION_NAMES",
    "FITTER_PARAMETERS",
    "SCENE_PATTERN",
    "Ch2UniplaneParams",
    "Ch3PlanarnerfParams",
    "Ch4OrientdreamParams",
    "Ch5Ea3dParams",
    "Ch6CutsParams",
    "Ch7OminiplaneParams",
    "Ch7WireframesParams",
    "Chapter",
    "PIPELINE_BUDGET_SECONDS",
    "ChapterParams",
    "ExistingDir",
    "ExistingFile",
    "Probability",
]


@dataclass(frozen=True)
class Chapter:
    """One chapter: its notebook, the schema of its ``params.yaml`` section and its run-time budgets.

    ``budget_seconds`` maps a profile to the wall time the chapter must finish in on a
    2-core CPU (checked by ``benchmarks/bench_chapters.py``, not by the tests).
    """

    name: str
    title: str
    notebook: str
    params_model: type[ChapterParams]
    budget_seconds: dict[str, float]


PIPELINE_BUDGET_SECONDS: dict[str, float] = {"smoke": 600.0, "default": 5400.0}
"""Wall time of every chapter together per profile on a 2-core CPU (DESIGN.md's budgets: smoke 10 min, default 90 min)."""

CHAPTERS: dict[str, Chapter] = {
    chapter.name: chapter
    for chapter in (
        Chapter(
            name="ch2_uniplane",
            title="Chapter 2 UniPlane: unified plane detection and reconstruction from posed monocular video",
            notebook="notebooks/ch2_uniplane.ipynb",
            params_model=Ch2UniplaneParams,
            # two trainings of the four networks (`seeds`)
            budget_seconds={"smoke": 90.0, "default": 1120.0},
        ),
        Chapter(
            name="ch3_planarnerf",
            title="Chapter 3 PlanarNeRF: online learning of planar primitives with neural fields",
            notebook="notebooks/ch3_planarnerf.ipynb",
            params_model=Ch3PlanarnerfParams,
            budget_seconds={"smoke": 90.0, "default": 800.0},
        ),
        Chapter(
            name="ch4_orientdream",
            title="Chapter 4 OrientDream: orientation-conditioned diffusion and text-to-3D",
            notebook="notebooks/ch4_orientdream.ipynb",
            params_model=Ch4OrientdreamParams,
            budget_seconds={"smoke": 90.0, "default": 830.0},
        ),
        Chapter(
            name="ch5_ea3d",
            title="Chapter 5 EA3D: edit anything for 3D objects",
            notebook="notebooks/ch5_ea3d.ipynb",
            params_model=Ch5Ea3dParams,
            budget_seconds={"smoke": 90.0, "default": 620.0},
        ),
        Chapter(
            name="ch6_cuts",
            title="Chapter 6 Learning where to cut from edited videos",
            notebook="notebooks/ch6_cuts.ipynb",
            params_model=Ch6CutsParams,
            # two trainings of every Table 6.1 row (`seeds`); the budgets together stay within the pipeline's
            budget_seconds={"smoke": 90.0, "default": 1380.0},
        ),
        Chapter(
            name="ch7_wireframes",
            title="§7.2 Aligning automated metrics with human experts for structured reconstruction",
            notebook="notebooks/ch7_wireframes.ipynb",
            params_model=Ch7WireframesParams,
            budget_seconds={"smoke": 60.0, "default": 180.0},
        ),
        Chapter(
            name="ch7_omniplane",
            title="§7.1 OminiPlane: reconstructing planes from single view, sparse view and monocular video",
            notebook="notebooks/ch7_omniplane.ipynb",
            params_model=Ch7OminiplaneParams,
            budget_seconds={"smoke": 60.0, "default": 410.0},
        ),
    )
}
