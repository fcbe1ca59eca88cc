"""The `when2ask-manip` command line: the top layer, the one place in the core package that
wires the skills and the mediator together."""

from when2ask_manip.cli.main import build_parser, main

__all__ = ["build_parser", "main"]
