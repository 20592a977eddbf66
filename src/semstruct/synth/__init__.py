"""Procedural data generators."""
