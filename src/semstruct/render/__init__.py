"""Rendering: RGB-D ray casting of synthetic scenes."""
