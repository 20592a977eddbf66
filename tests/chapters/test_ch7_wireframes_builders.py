"""semstruct.chapters.ch7_wireframes: every parameter reaches its library setting, and only from there."""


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


def test_no_field_a_builder_sets_has_a_library_default():
    seen = constructed_fields(lambda: property_settings(CHANGED), SETTINGS_CLASSES)
    assert set(seen) == {PropertySettings}
    assert fields_with_library_defaults(seen) == []
