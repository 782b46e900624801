"""Input and output: atomic writes and tables."""
