"""Statistics shared by the chapters: rank statistics and preference models."""
