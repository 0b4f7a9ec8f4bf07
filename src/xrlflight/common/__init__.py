"""Shared helpers with no domain knowledge: atomic files, plotting, typed configuration files."""
