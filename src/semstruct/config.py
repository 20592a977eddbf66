"""Loading and validating ``params.yaml``.

The file has a ``profile`` (one of :data:`PROFILES`), a ``profiles`` table of per-chapter
overrides, a ``runtime`` section (device, precision, threads, checkpoint interval; a
profile may override it too) and one section per chapter. The parameters a chapter runs with are its section
with the active profile's overrides laid on top. Everything is validated before anything
runs: every profile's overrides of every chapter, not only the active one, so a broken
``smoke`` table is caught on a ``default`` run too. A key written twice in one mapping is an
error (YAML would keep the last silently), and relative paths are checked against the
repository root the notebooks run in, not the shell's working directory.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from semstruct.chapters import CHAPTERS
from semstruct.core.runtime import DEVICE_PATTERN, PRECISIONS, RuntimeUnavailable, resolve_device
from semstruct.core.text import read_utf8
from semstruct.core.threads import AUTO, parse_threads

PROFILES = ("smoke", "default", "paper")
RUNTIME = "runtime"


class RuntimeParams(BaseModel):
    """The ``runtime`` section: where and how every training and inference loop runs.

    ``device``: ``auto`` (CUDA when present), ``cpu``, ``cuda`` or ``cuda:N``;
    ``precision``: ``32``, ``bf16-mixed`` or ``16-mixed`` (CUDA only); ``threads``: torch
    intra-op threads, ``auto`` (each of N semstruct jobs running at once on C usable cores
    uses ``max(1, C // N)``, :mod:`semstruct.core.threads`), 0 for torch's default or a fixed
    count; ``checkpoint_every_s``: the least time between two checkpoints of a running training.
    """

    model_config = ConfigDict(extra="forbid")

    device: str = Field("auto", pattern=DEVICE_PATTERN.pattern)
    precision: str = "32"
    threads: int | str = AUTO
    checkpoint_every_s: float = Field(120.0, ge=0)

    @field_validator("precision", mode="before")
    @classmethod
    def _precision_name(cls, value: Any) -> str:
        # YAML reads `precision: 32` as an integer
        text = str(value) if isinstance(value, (int, str)) and not isinstance(value, bool) else value
        if text not in PRECISIONS:
            raise ValueError(f"must be one of {', '.join(PRECISIONS)}")
        return text

    @field_validator("threads", mode="before")
    @classmethod
    def _thread_setting(cls, value: Any) -> int | str:
        return parse_threads(value)


class ParamsError(ValueError):
    """``params.yaml`` is malformed: the message names the key path, the value and what is allowed."""


class _UniqueKeyLoader(yaml.SafeLoader):
    """``yaml.SafeLoader`` that refuses a key repeated in one mapping, naming both lines."""

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict[Any, Any]:
        lines: dict[Any, int] = {}
        for key_node, _ in node.value:
            if key_node.tag == "tag:yaml.org,2002:merge":
                continue
            key = self.construct_object(key_node, deep=True)
            line = key_node.start_mark.line + 1
            try:
                first = lines.get(key)
            except TypeError:  # an unhashable key: the base class reports it
                break
            if first is not None:
                raise ParamsError(f"key {key!r} appears twice in one mapping: line {first} and line {line}")
            lines[key] = line
        return super().construct_mapping(node, deep=deep)


def load_params_file(path: str | Path) -> dict[str, Any]:
    """Read ``params.yaml`` into a dict.

    Raises
    ------
    ParamsError
        naming the file, when it is missing, not UTF-8 (with the byte
        position), not YAML, repeats a key (with both lines) or is not a mapping.
    """
    path = Path(path)
    if not path.is_file():
        raise ParamsError(f"{path}: parameter file not found")
    text = read_utf8(path, ParamsError)
    try:
        raw = yaml.load(text, Loader=_UniqueKeyLoader)
    except ParamsError as err:
        raise ParamsError(f"{path}: {err}") from None
    except yaml.YAMLError as err:
        raise ParamsError(f"{path}: not valid YAML: {err}") from err
    if not isinstance(raw, dict):
        raise ParamsError(f"{path}: must be a mapping with 'profile', 'profiles' and chapter sections")
    return raw


def _format_value(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


def _check_profile(raw: dict[str, Any]) -> str:
    profile = raw.get("profile", "default")
    if profile not in PROFILES:
        raise ParamsError(f"profile = {_format_value(profile)}: must be one of {', '.join(PROFILES)}")
    return profile


def _check_top_level(raw: dict[str, Any]) -> None:
    allowed = {"profile", "profiles", RUNTIME, *CHAPTERS}
    for key in raw:
        if key not in allowed:
            raise ParamsError(
                f"{key} = {_format_value(raw[key])}: unknown top-level key; "
                f"allowed: {', '.join(sorted(allowed))}"
            )
    profiles = raw.get("profiles", {}) or {}
    if not isinstance(profiles, dict):
        raise ParamsError(f"profiles = {_format_value(profiles)}: must be a mapping of profile name to overrides")
    for name, table in profiles.items():
        if name not in PROFILES:
            raise ParamsError(f"profiles.{name}: unknown profile; allowed: {', '.join(PROFILES)}")
        table = table or {}
        if not isinstance(table, dict):
            raise ParamsError(f"profiles.{name} = {_format_value(table)}: must be a mapping of chapter to overrides")
        for chapter, overrides in table.items():
            if chapter not in CHAPTERS and chapter != RUNTIME:
                raise ParamsError(
                    f"profiles.{name}.{chapter}: unknown chapter; allowed: {', '.join(sorted(CHAPTERS))} and {RUNTIME}"
                )
            if not isinstance(overrides or {}, dict):
                raise ParamsError(
                    f"profiles.{name}.{chapter} = {_format_value(overrides)}: must be a mapping of parameter overrides"
                )


_UNION_MEMBERS = {"int", "float", "str", "bool"}


def _first_error(errors: list[dict[str, Any]]) -> dict[str, Any]:
    """The error to report; for a value no member of a scalar union (``int | float``) accepts, the telling one.

    Pydantic reports one error per member, tagged by the member's type in the last ``loc``
    part (``epsilon[0].int``, ``epsilon[0].float``): the message comes from the member that
    got furthest (not a type mismatch) and the tag is dropped from the key path.
    """
    first = errors[0]
    loc = first["loc"]
    if not loc:
        return first
    members = [e for e in errors if len(e["loc"]) == len(loc) and e["loc"][:-1] == loc[:-1] and e["loc"][-1] in _UNION_MEMBERS]
    if len(members) < 2:
        return first
    telling = next((e for e in members if not e["type"].endswith("_type")), first)
    return {**telling, "loc": loc[:-1]}


def _validate_section(
    chapter: str, base: dict[str, Any], overrides: dict[str, Any], profile: str, root: str | Path
) -> BaseModel:
    """Validate one chapter section merged with one profile's overrides.

    Error messages name the key where the user wrote it: ``profiles.<p>.<chapter>.<key>`` when
    the bad value came from the override table, ``<chapter>.<key>`` otherwise. Relative
    paths are checked against ``root``.
    """
    model = RuntimeParams if chapter == RUNTIME else CHAPTERS[chapter].params_model
    merged = {**base, **overrides}
    try:
        return model.model_validate(merged, context={"root": Path(root)})
    except ValidationError as err:
        first = _first_error(err.errors())
        loc = first["loc"]
        top = str(loc[0]) if loc else ""
        prefix = f"profiles.{profile}.{chapter}" if top in overrides else chapter
        key_path = prefix + "".join(f"[{part}]" if isinstance(part, int) else f".{part}" for part in loc)
        if first["type"] == "extra_forbidden":
            allowed = ", ".join(sorted(model.model_fields))
            raise ParamsError(
                f"{key_path} = {_format_value(first['input'])}: unknown key; allowed keys: {allowed}"
            ) from None
        if not loc:  # a rule across keys of the section
            raise ParamsError(f"{key_path}: {first['msg']}") from None
        raise ParamsError(f"{key_path} = {_format_value(first.get('input'))}: {first['msg']}") from None


def validate_params(raw: dict[str, Any], root: str | Path = ".") -> str:
    """Validate a whole parameter mapping; return the active profile.

    ``root`` is the repository root the notebooks run in: relative path parameters must
    exist below it.

    Raises
    ------
    ParamsError
        naming the first bad key path, its value and what is allowed.
    """
    _check_top_level(raw)
    profile = _check_profile(raw)
    profiles = raw.get("profiles", {}) or {}
    for chapter in (RUNTIME, *CHAPTERS):
        base = raw.get(chapter) or {}
        if not isinstance(base, dict):
            raise ParamsError(f"{chapter} = {_format_value(base)}: must be a mapping of parameters")
        for name in PROFILES:
            overrides = (profiles.get(name) or {}).get(chapter) or {}
            _validate_section(chapter, base, overrides, name, root)
    return profile


def chapter_params(
    raw: dict[str, Any], chapter: str, profile: str | None = None, root: str | Path = "."
) -> tuple[str, dict[str, Any]]:
    """The validated parameters of one chapter under a profile.

    Parameters
    ----------
    raw : dict[str, Any]
        the parsed ``params.yaml``.
    chapter : str
        a key of :data:`semstruct.chapters.CHAPTERS`.
    profile : str, optional
        overrides ``raw['profile']`` when given.
    root : str or Path, optional
        the repository root the notebook runs in; relative paths are checked there.

    Returns
    -------
    tuple[str, dict[str, Any]]
        ``(profile, params)`` with ``params`` a plain dict of the validated, merged values.
    """
    if chapter not in CHAPTERS:
        raise ParamsError(f"chapter {chapter!r}: unknown; allowed: {', '.join(sorted(CHAPTERS))}")
    active = validate_params(raw, root)
    if profile is not None:
        if profile not in PROFILES:
            raise ParamsError(f"--profile = {profile!r}: must be one of {', '.join(PROFILES)}")
        active = profile
    base = raw.get(chapter) or {}
    overrides = ((raw.get("profiles") or {}).get(active) or {}).get(chapter) or {}
    model = _validate_section(chapter, base, overrides, active, root)
    return active, model.model_dump(mode="json")


def runtime_params(raw: dict[str, Any], profile: str | None = None, root: str | Path = ".") -> dict[str, Any]:
    """The validated ``runtime`` section under a profile, its device checked on this machine.

    Parameters
    ----------
    raw : dict[str, Any]
        the parsed ``params.yaml``.
    profile : str, optional
        overrides ``raw['profile']`` when given.
    root : str or Path, optional
        the repository root (for :func:`validate_params`).

    Returns
    -------
    dict[str, Any]
        ``device`` (resolved: ``cpu``, ``cuda`` or ``cuda:N``), ``precision``, ``threads``,
        ``checkpoint_every_s``.

    Raises
    ------
    ParamsError
        naming ``runtime.device`` (or the profile's override of it) when the device does
        not exist here, or ``runtime.precision`` for ``16-mixed`` without CUDA.
    """
    active = validate_params(raw, root) if profile is None else profile
    base = raw.get(RUNTIME) or {}
    overrides = ((raw.get("profiles") or {}).get(active) or {}).get(RUNTIME) or {}
    values = _validate_section(RUNTIME, base, overrides, active, root).model_dump()
    for key in ("device", "precision"):
        where = f"profiles.{active}.{RUNTIME}.{key}" if key in overrides else f"{RUNTIME}.{key}"
        try:
            if key == "device":
                values["device"] = resolve_device(values["device"])
            elif values["precision"] == "16-mixed" and not values["device"].startswith("cuda"):
                raise RuntimeUnavailable("16-mixed needs a CUDA device; use bf16-mixed or 32 on the CPU")
        except RuntimeUnavailable as err:
            raise ParamsError(f"{where} = {_format_value(values[key])}: {err}") from None
    return values
