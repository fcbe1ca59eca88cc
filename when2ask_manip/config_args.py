"""Frozen config dataclasses <-> argparse: one kebab-case flag per field, its doc as help."""

from __future__ import annotations

import argparse
import ast
import inspect
import shlex
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import MISSING, fields
from typing import Any

_SCALARS = {"int": int, "float": float, "str": str}


def _field_docs(cls: type) -> dict[str, str]:
    """Each field's `# comment`, used as its flag's help: the comment after the field on its
    line, with the comment lines below it; or, for a field with none on its line, the comment
    lines just above it."""
    docs: dict[str, str] = {}
    last, block = None, []  # the last field with a trailing doc; comment lines since a field
    for raw in inspect.getsource(cls).splitlines():
        line = raw.strip()
        if line.startswith("#"):
            block.append(line.lstrip("#").strip())
            continue
        is_field = ":" in line and not line.startswith(("def ", '"', "@", "class "))
        name = line.split(":", 1)[0].strip() if is_field else None
        if is_field and name.isidentifier() and "#" in line:
            if last is not None and block:
                docs[last] += " " + " ".join(block)
            docs[name] = line.split("#", 1)[1].strip()
            last = name
        elif is_field and name.isidentifier():
            if block:
                docs[name] = " ".join(block)
            last = None
        elif last is not None and block:
            docs[last] += " " + " ".join(block)
            last = None
        block = []
    return docs


def _converter(kind: str):
    """The argparse type of a field annotation: int, float, str, their `| None` forms (the
    text "none" gives None), anything else as a Python literal."""
    parts = [p.strip() for p in kind.split("|")]
    optional = "None" in parts
    parts = [p for p in parts if p != "None"]
    base = _SCALARS.get(parts[0]) if len(parts) == 1 else None
    if base is None:
        return ast.literal_eval
    if not optional:
        return base

    def convert(text: str):
        return None if text.lower() == "none" else base(text)

    convert.__name__ = base.__name__  # argparse names the type in its error message
    return convert


def config_fields(cls: type, only: Iterable[str] | None = None,
                  exclude: Iterable[str] = ()) -> list:
    """The dataclass fields that become flags."""
    keep = set(only) if only is not None else None
    return [f for f in fields(cls) if (keep is None or f.name in keep) and f.name not in exclude]


def add_config_args(parser: argparse.ArgumentParser | argparse._ArgumentGroup, cls: type, *,
                    only: Iterable[str] | None = None, exclude: Iterable[str] = (),
                    choices: Mapping[str, Sequence[Any]] | None = None,
                    aliases: Mapping[str, str | tuple[str, bool]] | None = None,
                    defaults: Mapping[str, Any] | None = None,
                    types: Mapping[str, Any] | None = None) -> None:
    """One flag per field of `cls` (`only` / `exclude` pick them): `--field-name`, booleans as
    `--x/--no-x`. `choices` restricts a field's values; `aliases` adds an older spelling, either
    another flag for a field ("--cache": "cache_path") or a switch that sets a boolean field
    ("--untuned": ("tuned", False)); `defaults` overrides the dataclass's default and `types`
    the argparse type (e.g. a checked positive int)."""
    docs, choices, aliases = _field_docs(cls), choices or {}, aliases or {}
    defaults, types = defaults or {}, types or {}
    extra: dict[str, list[str]] = {}
    for flag, target in aliases.items():
        if isinstance(target, str):
            extra.setdefault(target, []).append(flag)
    for f in config_fields(cls, only, exclude):
        flag = "--" + f.name.replace("_", "-")
        default = defaults.get(f.name, None if f.default is MISSING else f.default)
        kind = str(f.type)
        doc = docs.get(f.name, "").replace("%", "%%")  # argparse formats help with %
        if kind == "bool":
            parser.add_argument(flag, *extra.get(f.name, ()), dest=f.name,
                                action=argparse.BooleanOptionalAction, default=default, help=doc)
        else:
            parser.add_argument(flag, *extra.get(f.name, ()), dest=f.name,
                                type=types.get(f.name) or _converter(kind), default=default,
                                choices=choices.get(f.name),
                                help=f"{doc} (default: {default})")
    for flag, target in aliases.items():
        if not isinstance(target, str):
            name, value = target
            parser.add_argument(flag, dest=name, action="store_const", const=value,
                                help=f"the same as --{'' if value else 'no-'}"
                                     f"{name.replace('_', '-')}")


def config_from_args(cls: type, args: argparse.Namespace, **overrides: Any) -> Any:
    """`cls` from the parsed flags of its fields (fields without a flag keep their default)."""
    values = {f.name: getattr(args, f.name) for f in fields(cls) if hasattr(args, f.name)}
    return cls(**{**values, **overrides})


def config_flags(cls: type, config: Mapping[str, Any], skip: Iterable[str] = ()) -> list[str]:
    """The flags that give `config` (a dict of `cls`'s fields) back through add_config_args:
    the non-default fields, booleans as `--x` / `--no-x`; `skip` names fields to leave out."""
    defaults, skip = cls(), set(skip)
    flags = []
    for f in fields(cls):
        value = config.get(f.name, getattr(defaults, f.name))
        if f.name in skip or value == getattr(defaults, f.name):
            continue
        flag = f.name.replace("_", "-")
        if isinstance(value, bool):
            flags.append(f"--{flag}" if value else f"--no-{flag}")
        else:
            flags.append(f"--{flag} {shlex.quote(str(value))}")
    return flags
