"""Reusable networks and losses (hash grid, MnasNet, R3D, text encoder, DMTet, object field, evaluators)."""
