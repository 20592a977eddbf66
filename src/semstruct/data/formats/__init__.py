"""Readers and writers of real data formats (ScanNet export, PLY, OBJ, NeRF ``transforms.json``, video …)."""
