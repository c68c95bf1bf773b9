"""The ``substrate`` command line (see :mod:`substrate.cli.main`)."""

from .main import main

__all__ = ["main"]
