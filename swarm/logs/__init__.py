"""MCAP logs: writing (recorder) and reading back."""
