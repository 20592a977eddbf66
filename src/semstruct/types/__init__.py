"""The data containers every layer passes around: scenes, frames, fragments, point clouds, wireframes."""
