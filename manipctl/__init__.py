"""manipctl: robot manipulation from a YAML task file."""

__version__ = "0.1.0"

__all__ = ["__version__"]
