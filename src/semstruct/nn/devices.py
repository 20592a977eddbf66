"""Where a module computes: the device its parameters are on."""

from __future__ import annotations

import torch

__all__ = ["module_device"]


def module_device(module, default: torch.device | str = "cpu") -> torch.device:
    """The device of ``module``'s first parameter, or ``default`` for a callable without parameters."""
    parameters = getattr(module, "parameters", None)
    first = next(iter(parameters()), None) if callable(parameters) else None
    return first.device if first is not None else torch.device(default)
