"""Statistical analyses of results (preference models, rank statistics)."""
