"""Frozen config dataclasses <-> argparse: one kebab-case flag per field, its doc as help."""

from __future__ import annotations

import argparse
import ast
import inspect
from dataclasses import MISSING, fields
from typing import Any


def _field_docs(cls: type) -> dict[str, str]:
    """The trailing `# comment` of each field line, used as the flag's help."""
    docs: dict[str, str] = {}
    for line in inspect.getsource(cls).splitlines():
        line = line.strip()
        if ":" in line and "#" in line and not line.startswith(("#", "def ", '"')):
            name = line.split(":", 1)[0].strip()
            docs[name] = line.split("#", 1)[1].strip()
    return docs


def add_config_args(parser: argparse.ArgumentParser, cls: type) -> None:
    docs = _field_docs(cls)
    for f in fields(cls):
        flag = "--" + f.name.replace("_", "-")
        default = None if f.default is MISSING else f.default
        kind = str(f.type)
        if kind == "bool":
            parser.add_argument(flag, action=argparse.BooleanOptionalAction, default=default,
                                help=docs.get(f.name))
        else:
            conv = {"int": int, "float": float, "str": str}.get(kind, ast.literal_eval)
            parser.add_argument(flag, type=conv, default=default,
                                help=f"{docs.get(f.name, '')} (default: {default})")


def config_from_args(cls: type, args: argparse.Namespace) -> Any:
    return cls(**{f.name: getattr(args, f.name) for f in fields(cls)})
