"""Every chapter's schema defaults are the values of its params.yaml section: one default per parameter."""

import pytest
import yaml

from semstruct.chapters import CHAPTERS


@pytest.mark.parametrize("chapter", sorted(CHAPTERS))
def test_schema_defaults_are_the_params_yaml_section(repo_root, chapter):
    section = yaml.safe_load((repo_root / "params.yaml").read_text())[chapter]
    assert CHAPTERS[chapter].params_model().model_dump() == section
