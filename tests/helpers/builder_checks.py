"""Checks shared by the chapter builder tests: which settings a builder constructs, with which fields."""

from __future__ import annotations

import dataclasses
import importlib
from collections.abc import Callable, Iterable
from contextlib import ExitStack
from typing import Any
from unittest import mock


def constructed_fields(build: Callable[[], Any], classes: Iterable[str]) -> dict[type, set[str]]:
    """The keyword fields ``build()`` passes to each settings class of ``classes`` ("module:Name").

    The classes are patched in their defining modules, where the builders import them from.
    """
    seen: dict[type, set[str]] = {}
    with ExitStack() as stack:
        for spec in classes:
            module_name, _, name = spec.partition(":")
            module = importlib.import_module(module_name)
            cls = getattr(module, name)

            def make(*args: Any, _cls: type = cls, **kwargs: Any) -> Any:
                assert not args, f"{_cls.__name__} built with positional arguments"
                seen.setdefault(_cls, set()).update(kwargs)
                return _cls(**kwargs)

            stack.enter_context(mock.patch.object(module, name, make))
        build()
    return seen


def fields_with_library_defaults(seen: dict[type, set[str]]) -> list[str]:
    """``Class.field`` for every field a builder sets that also has a default in the library."""
    found = []
    for cls, names in seen.items():
        for f in dataclasses.fields(cls):
            if f.name in names and (f.default is not dataclasses.MISSING or f.default_factory is not dataclasses.MISSING):
                found.append(f"{cls.__name__}.{f.name}")
    return sorted(found)
