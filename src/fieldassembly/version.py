"""The package version (a module of its own so that any layer can read it without a cycle)."""

__version__ = "0.2.0"
