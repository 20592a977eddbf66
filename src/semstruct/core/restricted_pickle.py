"""Pickles and ``.npy`` object arrays read without running code from the file.

A pickle names the callables that rebuild its objects, so ``pickle.load`` (and
``np.load(allow_pickle=True)``) runs whatever a crafted file names. The formats this
package reads (PlanarRecon's ``plane_points.npy`` and ``fragments.pkl``) only need numpy
arrays, dtypes and scalars inside builtins containers; :class:`RestrictedUnpickler`
resolves exactly those globals and refuses every other one before it is called.
"""

from __future__ import annotations

import builtins
import codecs
import io
import pickle
from pathlib import Path
from typing import Any

import numpy as np
from numpy.lib import format as npy_format

__all__ = ["UnsafePickleError", "RestrictedUnpickler", "load_pickle", "load_npy"]

_NUMPY_GLOBALS = {
    ("multiarray", "_reconstruct"),
    ("multiarray", "scalar"),
    ("numeric", "_frombuffer"),
}
_BUILTINS = {"list", "dict", "tuple", "set", "frozenset", "int", "float", "complex", "bool", "str", "bytes", "bytearray"}


class UnsafePickleError(pickle.UnpicklingError, ValueError):
    """A pickle names a global outside the allowed types; the message names the file and the global."""


class RestrictedUnpickler(pickle.Unpickler):
    """An unpickler that rebuilds numpy arrays, dtypes and scalars and builtins containers only.

    Numpy's pickles name ``numpy.core.*`` (numpy 1) or ``numpy._core.*`` (numpy 2); both
    resolve to the installed numpy's functions.
    """

    def find_class(self, module: str, name: str) -> Any:
        if module in ("builtins", "__builtin__") and name in _BUILTINS:
            return getattr(builtins, name)
        if module == "_codecs" and name == "encode":  # protocol 2 stores bytes as encode(str, "latin1")
            return codecs.encode
        if module == "numpy" and name in ("ndarray", "dtype"):
            return getattr(np, name)
        parts = module.split(".")
        if len(parts) == 3 and parts[0] == "numpy" and parts[1] in ("core", "_core") and (parts[2], name) in _NUMPY_GLOBALS:
            return getattr(getattr(np._core, parts[2]), name)
        raise UnsafePickleError(f"refused global {module}.{name}: only numpy arrays and builtins containers are allowed")


def _restricted_load(stream: io.BufferedIOBase, path: Path) -> Any:
    try:
        return RestrictedUnpickler(stream).load()
    except UnsafePickleError as err:
        raise UnsafePickleError(f"{path}: {err}") from None
    except Exception as err:  # a damaged pickle fails in many ways (EOF, bad opcode, bad memo, bad args)
        raise ValueError(f"{path}: not a readable pickle ({type(err).__name__}: {err})") from None


def load_pickle(path: str | Path) -> Any:
    """Unpickle ``path`` with :class:`RestrictedUnpickler`.

    Raises
    ------
    UnsafePickleError
        naming the file and the first refused global.
    ValueError
        naming the file, when it is not a complete pickle.
    """
    path = Path(path)
    with path.open("rb") as stream:
        return _restricted_load(stream, path)


def load_npy(path: str | Path) -> np.ndarray:
    """Read a ``.npy`` file; object arrays are unpickled with :class:`RestrictedUnpickler`.

    ``np.load(allow_pickle=True)`` cannot take another unpickler, so the header is parsed
    here and, for an object dtype, the rest of the file (``np.save``'s pickle of the array)
    is read with the restricted one.

    Raises
    ------
    UnsafePickleError
        an object array names a refused global (the file is named).
    ValueError
        naming the file, when it is not a ``.npy`` array of format 1.0 or 2.0,
        or its pickle is damaged or does not hold an array of the header's shape.
    """
    path = Path(path)
    with path.open("rb") as stream:
        try:
            version = npy_format.read_magic(stream)
            readers = {(1, 0): npy_format.read_array_header_1_0, (2, 0): npy_format.read_array_header_2_0}
            if version not in readers:
                raise ValueError(f"unsupported .npy format version {version[0]}.{version[1]}")
            shape, _, dtype = readers[version](stream)
            if not dtype.hasobject:
                stream.seek(0)
                return npy_format.read_array(stream, allow_pickle=False)
        except ValueError as err:
            raise ValueError(f"{path}: not a readable .npy array ({err})") from None
        array = _restricted_load(stream, path)
    if not isinstance(array, np.ndarray) or array.shape != shape:
        raise ValueError(f"{path}: the pickled payload is not the {shape} object array its header declares")
    return array
