"""A package's public API resolved on first use (the pattern of scikit-image's ``lazy_loader``).

A method package lists which of its modules defines each public name; importing the
package stays cheap (no torch import for a user who only wants a plot helper) and
``dir(package)`` and ``__all__`` list the whole API.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping


def lazy_api(package: str, names: Mapping[str, str]) -> tuple[Callable[[str], object], Callable[[], list[str]], list[str]]:
    """``(__getattr__, __dir__, __all__)`` for ``package`` whose name ``n`` lives in submodule ``names[n]``.

    Parameters
    ----------
    package : str
        The package's ``__name__``.
    names : mapping of str to str
        Public name → the submodule (relative to ``package``) that defines it.

    Returns
    -------
    tuple
        The module-level ``__getattr__`` and ``__dir__`` functions and the sorted ``__all__``.
    """
    public = sorted(names)

    def __getattr__(name: str) -> object:
        if name not in names:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        return getattr(importlib.import_module(f"{package}.{names[name]}"), name)

    def __dir__() -> list[str]:
        return public

    return __getattr__, __dir__, public
