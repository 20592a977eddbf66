"""One package per method of the dissertation; each package's ``__init__`` is its public API."""
