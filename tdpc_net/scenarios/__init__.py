"""The shipped scenario files (``paper.toml``: every key, its unit, the built-in defaults)."""
