"""Hostile params.yaml: non-finite floats, repeated keys, bad bytes and relative paths are refused naming the key, line or byte."""

import copy
import math

import pytest
import yaml

from semstruct.chapters import CHAPTERS
from semstruct.config import ParamsError, chapter_params, load_params_file, validate_params


@pytest.fixture()
def raw(repo_root):
    return yaml.safe_load((repo_root / "params.yaml").read_text())


def _float_fields():
    """(chapter, key) of every plain float parameter of every chapter."""
    for name, chapter in CHAPTERS.items():
        for key, field in chapter.params_model.model_fields.items():
            if field.annotation is float:
                yield name, key


@pytest.mark.parametrize("value", [math.inf, -math.inf, math.nan])
@pytest.mark.parametrize(("chapter", "key"), list(_float_fields()))
def test_every_float_parameter_must_be_finite(raw, chapter, key, value):
    bad = copy.deepcopy(raw)
    bad.setdefault(chapter, {})[key] = value
    with pytest.raises(ParamsError, match=rf"^{chapter}\.{key} = {value!r}: Input should be a finite number"):
        validate_params(bad)


@pytest.mark.parametrize(
    ("mutate", "expected"),
    [
        (lambda r: r["ch7_wireframes"].update(severities=[0.5, math.nan]), "ch7_wireframes.severities[1] = nan"),
        (lambda r: r["ch3_planarnerf"].update(ablation_tau_dist=[math.inf]), "ch3_planarnerf.ablation_tau_dist[0] = inf"),
        (lambda r: r["ch6_cuts"].update(clip_seconds=[4.0, math.inf]), "ch6_cuts.clip_seconds[1] = inf"),
        (lambda r: r["ch3_planarnerf"]["ablation_fitter"].update(epsilon=[math.inf]), "ch3_planarnerf.ablation_fitter.epsilon[0] = inf: Input should be a finite number"),
        (lambda r: r["profiles"]["smoke"].setdefault("ch7_wireframes", {}).update(iou_radius=math.inf), "profiles.smoke.ch7_wireframes.iou_radius = inf"),
    ],
)
def test_non_finite_floats_in_lists_and_profiles(raw, mutate, expected):
    bad = copy.deepcopy(raw)
    mutate(bad)
    with pytest.raises(ParamsError, match="finite number") as err:
        validate_params(bad)
    assert expected in str(err.value)


def test_inf_written_in_yaml_is_refused(tmp_path, repo_root):
    text = (repo_root / "params.yaml").read_text().replace("\n  iou_radius: 0.5\n", "\n  iou_radius: .inf\n")
    assert "iou_radius: .inf" in text
    (tmp_path / "params.yaml").write_text(text)
    with pytest.raises(ParamsError, match=r"ch7_wireframes\.iou_radius = inf: Input should be a finite number"):
        chapter_params(load_params_file(tmp_path / "params.yaml"), "ch7_wireframes")


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("profile: default\nch7_wireframes:\n  n_buildings: 40\n  seed: 1\n  n_buildings: 3\n", "key 'n_buildings' appears twice in one mapping: line 3 and line 5"),
        ("profile: default\nprofile: smoke\n", "key 'profile' appears twice in one mapping: line 1 and line 2"),
        ("profile: default\nprofiles:\n  smoke:\n    ch6_cuts: {epochs: 1, epochs: 2}\n", "key 'epochs' appears twice in one mapping: line 4 and line 4"),
    ],
)
def test_repeated_keys_name_both_lines(tmp_path, text, expected):
    path = tmp_path / "params.yaml"
    path.write_text(text)
    with pytest.raises(ParamsError) as err:
        load_params_file(path)
    assert str(err.value) == f"{path}: {expected}"


def test_a_key_repeated_in_different_mappings_is_fine(tmp_path):
    path = tmp_path / "params.yaml"
    path.write_text("ch6_cuts:\n  seed: 1\nch7_wireframes:\n  seed: 2\n")
    assert load_params_file(path) == {"ch6_cuts": {"seed": 1}, "ch7_wireframes": {"seed": 2}}


def test_non_utf8_byte_names_file_and_position(tmp_path):
    path = tmp_path / "params.yaml"
    path.write_bytes(b"profile: default\n# caf\xe9 comment\nch6_cuts: {}\n")
    with pytest.raises(ParamsError) as err:
        load_params_file(path)
    assert str(err.value) == f"{path}: not UTF-8 text: byte 0xe9 at position 22 (line 2)"
    assert "\n" not in str(err.value)


def test_relative_paths_resolve_against_the_repository_root(raw, tmp_path, monkeypatch):
    (tmp_path / "data").mkdir()
    (tmp_path / "data" / "rank.csv").write_text("rater,item_a,item_b,item_c,ranking\n")
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    good = copy.deepcopy(raw)
    good["ch7_wireframes"]["rankings_csv"] = "data/rank.csv"
    _, params = chapter_params(good, "ch7_wireframes", root=tmp_path)
    assert params["rankings_csv"] == "data/rank.csv"  # the notebook runs in the root and reads it as written
    with pytest.raises(ParamsError, match=rf"rankings_csv = 'data/rank.csv': Value error, file not found: data/rank.csv \(looked for {elsewhere}/data/rank.csv\)"):
        chapter_params(good, "ch7_wireframes", root=elsewhere)
