"""Readers and writers for real data formats."""
