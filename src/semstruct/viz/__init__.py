"""Rerun recordings and matplotlib figures."""
