"""semstruct.chapters.ch7_wireframes: every parameter reaches its library setting, and only from there."""

import json

import yaml
from builder_checks import constructed_fields, fields_with_library_defaults

from semstruct.chapters.ch7_wireframes import Ch7WireframesParams, property_settings
from semstruct.methods.wireframes.properties import PropertySettings

SETTINGS_CLASSES = ("semstruct.methods.wireframes.properties:PropertySettings",)

#: Every value differs from its default, so a parameter that does not arrive shows.
CHANGED = Ch7WireframesParams(smoothness_steps=7, smoothness_step=0.1)


def test_changed_values_differ_from_the_defaults():
    defaults = Ch7WireframesParams()
    assert not [k for k in CHANGED.model_fields_set if getattr(CHANGED, k) == getattr(defaults, k)]


def test_property_settings_take_the_smoothness_path():
    s = property_settings(CHANGED)
    assert isinstance(s, PropertySettings)
    assert (s.smoothness_steps, s.smoothness_step, s.steps) == (7, 0.1, 3)


def test_schema_defaults_are_the_params_yaml_section(repo_root):
    section = yaml.safe_load((repo_root / "params.yaml").read_text())["ch7_wireframes"]
    assert Ch7WireframesParams().model_dump() == section


def test_the_notebook_defaults_validate(repo_root):
    """The parameters cell (smoke-sized) is a valid parameter set."""
    nb = json.loads((repo_root / "notebooks" / "ch7_wireframes.ipynb").read_text())
    namespace: dict = {}
    exec("".join(next(c for c in nb["cells"] if c["cell_type"] == "code")["source"]), namespace)
    assert Ch7WireframesParams.from_namespace(namespace).smoothness_steps == 5


def test_no_field_a_builder_sets_has_a_library_default():
    seen = constructed_fields(lambda: property_settings(CHANGED), SETTINGS_CLASSES)
    assert set(seen) == {PropertySettings}
    assert fields_with_library_defaults(seen) == []
