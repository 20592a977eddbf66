"""What every chapter's parameter schema shares: the :class:`ChapterParams` base, path validators, common types."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Annotated, Any, Self

from pydantic import AfterValidator, BaseModel, ConfigDict, Field, ValidationInfo

__all__ = ["ChapterParams", "ExistingDir", "ExistingFile", "Probability", "Seeds", "training_seeds"]

Probability = Annotated[float, Field(ge=0.0, le=1.0)]
Seeds = Annotated[int, Field(ge=1, description="trainings of the chapter's networks, with seeds seed, seed + 1, …; a claim is decided where all of them agree")]


def _resolve(value: str, info: ValidationInfo) -> Path:
    """``value`` as the notebooks see it: a relative path is taken from the repository root.

    The root comes from the validation context (``{"root": ...}``, given by
    :mod:`semstruct.config`); without one it is the working directory.
    """
    path = Path(value)
    root = (info.context or {}).get("root")
    return path if path.is_absolute() or root is None else Path(root) / path


def _where(value: str, path: Path) -> str:
    return value if str(path) == value else f"{value} (looked for {path})"


def _existing_file(value: str, info: ValidationInfo) -> str:
    path = _resolve(value, info)
    if not path.is_file():
        raise ValueError(f"file not found: {_where(value, path)}")
    return value


def _existing_dir(value: str, info: ValidationInfo) -> str:
    path = _resolve(value, info)
    if not path.is_dir():
        raise ValueError(f"folder not found: {_where(value, path)}")
    return value


ExistingFile = Annotated[str, AfterValidator(_existing_file)]
ExistingDir = Annotated[str, AfterValidator(_existing_dir)]


class ChapterParams(BaseModel):
    """Common base: unknown keys are errors, every float is finite, every chapter has a seed.

    ``allow_inf_nan=False`` applies to every float field of every chapter, in lists and
    mappings too: no parameter documents infinity or NaN as a value.
    """

    model_config = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False)

    seed: int = Field(0, ge=0, description="seed of every random draw in the chapter")

    @classmethod
    def from_namespace(cls, namespace: Mapping[str, Any], root: str | Path | None = None) -> Self:
        """The validated parameters among the names of ``namespace`` (a notebook's ``globals()``).

        Other names are ignored; ``root`` resolves relative paths as in :mod:`semstruct.config`
        (default: the working directory, the repository root when a notebook runs).
        """
        values = {name: namespace[name] for name in cls.model_fields if name in namespace}
        return cls.model_validate(values, context=None if root is None else {"root": Path(root)})


def training_seeds(params: ChapterParams) -> list[int]:
    """The seeds of a chapter's repeated trainings: ``params.seeds`` of them, ``seed``, ``seed + 1``, …

    For a chapter whose schema has ``seeds`` (:data:`Seeds`). A seed sets the networks' initial
    weights and the order of their training data; the chapter's data come from ``seed`` alone, so
    every training is scored on the same samples."""
    return [params.seed + k for k in range(params.seeds)]
