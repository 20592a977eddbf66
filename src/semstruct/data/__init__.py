"""Data: readers and writers of real formats (:mod:`~semstruct.data.formats`) and procedural generators (:mod:`~semstruct.data.synth`)."""
