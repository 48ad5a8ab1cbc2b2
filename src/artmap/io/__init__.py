"""Data in and out: the artifacts-map YAML, atomic saves (recordings come later)."""
