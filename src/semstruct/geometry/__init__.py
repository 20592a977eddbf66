"""Geometric types and operations shared by the chapters."""
