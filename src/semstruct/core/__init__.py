"""Checks and primitives every layer may use: atomic outputs, safe loading of untrusted files, timing."""
