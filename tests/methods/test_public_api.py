"""Every method package's public API resolves, and names outside it are refused."""

import importlib

import pytest

METHODS = ["uniplane", "planarrecon", "planarnerf", "ominiplane", "orientdream", "ea3d", "cuts", "wireframes"]


@pytest.mark.parametrize("method", METHODS)
def test_every_public_name_resolves_to_its_module(method):
    package = importlib.import_module(f"semstruct.methods.{method}")
    assert package.__all__ and dir(package) == package.__all__
    for name in package.__all__:
        value = getattr(package, name)
        module = getattr(value, "__module__", None)
        if module is not None and callable(value):  # functions and classes say where they live
            assert module.startswith(f"semstruct.methods.{method}."), (name, module)


def test_an_unknown_name_is_an_attribute_error():
    package = importlib.import_module("semstruct.methods.planarrecon")
    with pytest.raises(AttributeError, match="semstruct.methods.planarrecon.*has no attribute 'nothing'"):
        package.nothing  # noqa: B018
    with pytest.raises(ImportError):
        exec("from semstruct.methods.planarrecon import nothing")
