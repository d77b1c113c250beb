"""Bundled scenario files (TOML): ``paper.toml`` is the paper's experiment."""
