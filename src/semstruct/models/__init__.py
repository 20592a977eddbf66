"""Networks, losses and per-method pipelines, one module per method."""
