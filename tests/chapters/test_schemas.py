"""Every chapter's schema defaults are the values of its params.yaml section, and its notebook's
parameters cell is a valid parameter set: one default per parameter."""

import json

import pytest
import yaml

from semstruct.chapters import CHAPTERS, PIPELINE_BUDGET_SECONDS
from semstruct.chapters.ch2_uniplane import Ch2UniplaneParams
from semstruct.chapters.ch6_cuts import Ch6CutsParams
from semstruct.chapters.schema import training_seeds


@pytest.mark.parametrize("chapter", sorted(CHAPTERS))
def test_schema_defaults_are_the_params_yaml_section(repo_root, chapter):
    section = yaml.safe_load((repo_root / "params.yaml").read_text())[chapter]
    assert CHAPTERS[chapter].params_model().model_dump() == section


@pytest.mark.parametrize("chapter", sorted(CHAPTERS))
def test_the_notebook_parameters_cell_validates(repo_root, chapter):
    """The first code cell (smoke-sized, for "Run all" in JupyterLab) passes the chapter's schema unchanged."""
    nb = json.loads((repo_root / "notebooks" / f"{chapter}.ipynb").read_text())
    cell = next(c for c in nb["cells"] if c["cell_type"] == "code")
    assert "parameters" in cell["metadata"].get("tags", [])
    namespace: dict = {}
    exec("".join(cell["source"]), namespace)
    params = CHAPTERS[chapter].params_model().from_namespace(namespace)
    assert params.model_dump() == {k: namespace[k] for k in params.model_dump()}


@pytest.mark.parametrize("profile", sorted(PIPELINE_BUDGET_SECONDS))
def test_the_chapters_budgets_add_up_to_at_most_the_pipeline_s(profile):
    assert sum(c.budget_seconds[profile] for c in CHAPTERS.values()) <= PIPELINE_BUDGET_SECONDS[profile]


def test_training_seeds_count_up_from_the_seed():
    assert training_seeds(Ch2UniplaneParams(seed=5, seeds=3)) == [5, 6, 7]
    assert training_seeds(Ch6CutsParams(seed=2, seeds=1)) == [2]
    with pytest.raises(ValueError, match="seeds\n  Input should be greater than or equal to 1"):
        Ch2UniplaneParams(seeds=0)
