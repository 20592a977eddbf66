"""semstruct: experiments of *Semantic structure in understanding and generation of the 3D world*.

Subpackages are layers; a module imports only its own layer and earlier ones (``tests/test_layers.py``):
``core`` → ``types`` (data containers) → ``geometry`` → ``render`` → ``data`` (formats and
generators) → ``nn`` → ``metrics`` → ``stats`` → ``viz`` → ``methods`` (one package per method) →
``chapters`` → ``config`` → ``report`` → ``run`` → ``cli``.
"""

__version__ = "0.1.0"

# A notebook kernel started by `semstruct run` (or `make lab`) carries SEMSTRUCT_THREADS: it
# follows the thread policy from its first import of the package (semstruct.core.threads).
import os as _os

if _os.environ.get("SEMSTRUCT_THREADS"):
    from semstruct.core.runtime import install_from_environment as _install

    _install()
del _os
