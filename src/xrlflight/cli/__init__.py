"""The `xrlflight` command: one module per subcommand, thin parsing that calls the rooms."""

from xrlflight.cli.main import build_parser, main

__all__ = ["build_parser", "main"]
