"""Command line interface: ``ehl-jax COMMAND ...`` (a thin layer over the API)."""

from ._main import build_parser, main, run

__all__ = ["build_parser", "main", "run"]
