"""Reusable networks and losses (hash grid, MnasNet, R3D, guided UNet, text encoder, DMTet, object field, evaluators)."""
