"""Subcommands of `xrlflight` that live in their own modules: each has add_parser(sub)."""
