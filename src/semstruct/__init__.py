"""semstruct: experiments of *Semantic structure in understanding and generation of the 3D world*.

Subpackages follow the data flow of the workspace: ``synth`` and ``io`` make or read data,
``geometry`` holds shared geometric types, ``metrics`` scores results, ``analysis`` holds
statistics over them, ``viz`` writes recordings and figures, ``report`` writes the claims
ledger, and ``config``/``run``/``cli`` drive the chapter notebooks.
"""

__version__ = "0.1.0"
