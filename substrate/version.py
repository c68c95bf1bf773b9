"""The package version (a leaf module: writers stamp it into their headers)."""

__version__ = "0.1.0"
