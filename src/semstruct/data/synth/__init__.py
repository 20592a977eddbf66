"""Procedural data generators: rooms and walkthroughs, objects, footage, buildings and their corruptions."""
