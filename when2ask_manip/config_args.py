"""Frozen config dataclasses <-> argparse: one kebab-case flag per field, its doc as help.

A field whose type is itself a config dataclass (a nested config, e.g. a run's `engine`) gets
dotted flags, one per field of it (`--engine.num-envs`), each also under its flat spelling
(`--num-envs`) where no other field has that name: the spelling the commands had before."""

from __future__ import annotations

import argparse
import ast
import inspect
import math
import shlex
import types
import typing
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import MISSING, field, fields, is_dataclass
from typing import Any

_SCALARS = {"int": int, "float": float, "str": str}


def _field_docs(cls: type) -> dict[str, str]:
    """Each field's `# comment`, used as its flag's help: the comment after the field on its
    line, with the comment lines below it; or, for a field with none on its line, the comment
    lines just above it. Inherited fields keep their base class's docs."""
    docs: dict[str, str] = {}
    for base in reversed(cls.__mro__[1:]):
        if is_dataclass(base):
            docs.update(_field_docs(base))
    docs.update(_own_field_docs(cls))
    return docs


def _own_field_docs(cls: type) -> dict[str, str]:
    """_field_docs of the fields written in `cls`'s own source."""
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
    text "none" gives None), a tuple's or list's item type (the flag's items), anything else
    as a Python literal."""
    if kind.startswith(("tuple[", "list[")):  # a flag with nargs or action="append": each item
        return _SCALARS.get(kind.split("[", 1)[1].split(",")[0].rstrip("]").strip(),
                            ast.literal_eval)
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


def setting(default: Any, *, low: float | None = None, high: float | None = None,
            above: float | None = None, choices: Sequence[Any] | None = None) -> Any:
    """A config field with what its values may be, checked by check_fields (and `choices`
    offered by its flag): `low` / `high` bound a number (inclusive), `above` from below
    (exclusive: a rate or a size that must not be 0), `choices` lists the allowed values. A
    bounded number must be finite."""
    meta = {k: v for k, v in (("low", low), ("high", high), ("above", above),
                              ("choices", choices)) if v is not None}
    return field(default=default, metadata=meta)


def _bound_text(meta: Mapping[str, Any]) -> str:
    """A setting()'s bounds in words: "in [0, 1]", "in (0, 10]", ">= 1", "> 0" or "<= 5"."""
    low, high, above = meta.get("low"), meta.get("high"), meta.get("above")
    if (low is not None or above is not None) and high is not None:
        return f"in [{low}, {high}]" if above is None else f"in ({above:g}, {high:g}]"
    if low is not None or above is not None:
        return f">= {low}" if above is None else f"> {above:g}"
    return f"<= {high}"


def _out_of_bounds(value: Any, meta: Mapping[str, Any]) -> bool:
    """Whether a number breaks its setting()'s bounds (non-finite breaks any bound)."""
    low, high, above = meta.get("low"), meta.get("high"), meta.get("above")
    if low is None and high is None and above is None:
        return False
    return (not math.isfinite(value) or (low is not None and value < low)
            or (above is not None and value <= above) or (high is not None and value > high))


def check_fields(config: Any) -> None:
    """Checks every field of a config dataclass against its annotation (int, float, str,
    bool, their `| None` forms; a nested config's type) and its setting() bounds and choices:
    a ValueError naming the field, the value and what is allowed."""
    hints = typing.get_type_hints(type(config))
    for f in fields(config):
        value, kind, meta = getattr(config, f.name), hints[f.name], f.metadata
        union = typing.get_origin(kind) in (typing.Union, types.UnionType)
        args = typing.get_args(kind) if union else ()
        if value is None and type(None) in args:
            continue
        base = next((a for a in args if a is not type(None)), kind) if union else kind
        ok = {bool: lambda v: isinstance(v, bool),
              int: lambda v: isinstance(v, int) and not isinstance(v, bool),
              float: lambda v: isinstance(v, (int, float)) and not isinstance(v, bool),
              str: lambda v: isinstance(v, str)}.get(base)
        what = {bool: "True or False", int: "an int", float: "a number", str: "a string"}
        if ok is not None and not ok(value):
            raise ValueError(f"{f.name}={value!r} is not allowed; it must be {what[base]}")
        if isinstance(base, type) and is_dataclass(base) and not isinstance(value, base):
            raise ValueError(f"{f.name}={value!r} is not allowed; it must be of type "
                             f"{base.__name__}")
        if isinstance(value, (tuple, list)):  # a list setting: its items are checked
            bad = [v for v in value if ("choices" in meta and v not in meta["choices"])
                   or _out_of_bounds(v, meta)]
            if bad:
                allowed = (f"items from {tuple(meta['choices'])}" if "choices" in meta
                           else f"items {_bound_text(meta)}")
                raise ValueError(f"{f.name}={value!r} is not allowed ({bad}); it must hold "
                                 f"{allowed}")
            continue
        if "choices" in meta and value not in meta["choices"]:
            raise ValueError(f"{f.name}={value!r} is not allowed; use one of "
                             f"{tuple(meta['choices'])}")
        if _out_of_bounds(value, meta):
            raise ValueError(f"{f.name}={value!r} is not allowed; it must be "
                             f"{what.get(base, 'a value')} {_bound_text(meta)}")


def nested_configs(cls: type) -> dict[str, type]:
    """{field name: config dataclass} of the fields of `cls` that are themselves configs."""
    hints = typing.get_type_hints(cls)
    return {f.name: hints[f.name] for f in fields(cls)
            if isinstance(hints.get(f.name), type) and is_dataclass(hints[f.name])}


def _default(f) -> Any:
    if f.default is not MISSING:
        return f.default
    return f.default_factory() if f.default_factory is not MISSING else None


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
                    types: Mapping[str, Any] | None = None,
                    check_bounds: bool = False, required: Iterable[str] = (),
                    flag_kwargs: Mapping[str, Mapping[str, Any]] | None = None) -> None:
    """One flag per field of `cls` (`only` / `exclude` pick them): `--field-name`, booleans as
    `--x/--no-x`. `choices` restricts a field's values; `aliases` adds an older spelling, either
    another flag for a field ("--cache": "cache_path") or a switch that sets a boolean field
    ("--untuned": ("tuned", False)); `defaults` overrides the dataclass's default and `types`
    the argparse type (e.g. a checked positive int); `check_bounds` makes each flag refuse a
    value outside its setting()'s bounds as it parses (else the config refuses it when made);
    the fields in `required` must be given (a field whose default None stands for "unset");
    `flag_kwargs` passes more argparse settings for a field's flag (`nargs`, `action="append"`,
    `metavar`)."""
    docs, choices, aliases = _field_docs(cls), choices or {}, aliases or {}
    flag_kwargs = flag_kwargs or {}
    defaults, types = defaults or {}, types or {}
    extra: dict[str, list[str]] = {}
    for flag, target in aliases.items():
        if isinstance(target, str):
            extra.setdefault(target, []).append(flag)
    nested = nested_configs(cls)
    taken = {f.name for f in fields(cls)}
    for f in config_fields(cls, only, exclude):
        if f.name in nested:  # its fields as dotted flags (flat alias where no clash)
            sub, sub_default = nested[f.name], _default(f)
            sub_docs = _field_docs(sub)
            for g in fields(sub):
                dest = f"{f.name}.{g.name}"
                if dest in exclude or (only is not None and dest not in only
                                       and f.name not in only):
                    continue
                flat = [] if g.name in taken else ["--" + g.name.replace("_", "-")]
                taken.add(g.name)
                _add_flag(parser, ["--" + dest.replace("_", "-"), *flat, *extra.get(dest, ())],
                          dest, str(g.type), defaults.get(dest, getattr(sub_default, g.name)),
                          sub_docs.get(g.name, ""), types.get(dest),
                          choices.get(dest, g.metadata.get("choices")),
                          g.metadata if check_bounds else None)
            continue
        _add_flag(parser, ["--" + f.name.replace("_", "-"), *extra.get(f.name, ())], f.name,
                  str(f.type), defaults.get(f.name, _default(f)), docs.get(f.name, ""),
                  types.get(f.name), choices.get(f.name, f.metadata.get("choices")),
                  f.metadata if check_bounds else None, f.name in set(required),
                  flag_kwargs.get(f.name, {}))
    for flag, target in aliases.items():
        if not isinstance(target, str):
            name, value = target
            spelled = name.replace("_", "-")
            same = (f"--{'' if value else 'no-'}{spelled}" if isinstance(value, bool)
                    else f"--{spelled} {value}")
            parser.add_argument(flag, dest=name, action="store_const", const=value,
                                help=f"the same as {same}")


def _bounded(convert, meta: Mapping[str, Any]):
    """`convert` that also refuses a value outside a setting()'s bounds, as the flag parses
    (the message argparse prints after the flag's name)."""
    def parse(text: str):
        value = convert(text)
        if value is not None and _out_of_bounds(value, meta):
            if meta.get("low") == 1 and not meta.keys() & {"high", "above"} \
                    and isinstance(value, int):
                raise argparse.ArgumentTypeError(f"{value} is not a positive int")
            what = "an int" if isinstance(value, int) else "a number"
            raise argparse.ArgumentTypeError(f"{value} is not allowed; it must be {what} "
                                             f"{_bound_text(meta)}")
        return value

    parse.__name__ = getattr(convert, "__name__", "value")
    return parse


def _comma_items(convert, choices: Sequence[Any] | None, meta: Mapping[str, Any]):
    """A comma-separated flag value as a tuple, each item converted and checked against the
    field's choices and bounds (the message argparse prints after the flag's name)."""
    def parse(text: str) -> tuple:
        items = tuple(convert(t.strip()) for t in text.split(",") if t.strip())
        bad = [i for i in items if (choices is not None and i not in choices)
               or (meta and _out_of_bounds(i, meta))]
        if bad:
            allowed = (f"some of {', '.join(map(str, choices))}" if choices is not None
                       else f"items {_bound_text(meta)}")
            raise argparse.ArgumentTypeError(f"{', '.join(map(str, bad))} not allowed; "
                                             f"give {allowed}, comma-separated")
        return items

    parse.__name__ = "comma-separated list"
    return parse


def _add_flag(parser, flags: list[str], dest: str, kind: str, default: Any, doc: str,
              kind_type: Any, choices: Sequence[Any] | None, meta=None,
              required: bool = False, more: Mapping[str, Any] | None = None) -> None:
    doc = doc.replace("%", "%%")  # argparse formats help with %
    # A dotted dest would show as ENV.SKILL; the field's own name reads better.
    metavar = dest.rsplit(".", 1)[-1].upper() if "." in dest and choices is None else None
    if kind in ("bool", "bool | None"):  # (None: the command decides; --x / --no-x override)
        parser.add_argument(*flags, dest=dest, action=argparse.BooleanOptionalAction,
                            default=default, help=doc)
    else:
        meta = meta or {}
        more = dict(more or {})
        if kind_type is None and kind.startswith(("tuple[", "list[")) \
                and not more.keys() & {"nargs", "action"}:
            # One flag value, its items comma-separated ("--rooms a,b"), each item checked.
            kind_type, choices = _comma_items(_converter(kind), choices, meta), None
            if isinstance(default, (tuple, list)):
                more.setdefault("metavar", "A,B,...")
        elif kind_type is None and meta.keys() & {"low", "high", "above"}:
            kind_type = _bounded(_converter(kind), meta)
        kwargs = {"metavar": metavar, **more}
        parser.add_argument(*flags, dest=dest, type=kind_type or _converter(kind),
                            default=default, choices=choices, required=required,
                            help=doc if required else f"{doc} (default: {default})", **kwargs)


def config_from_args(cls: type, args: argparse.Namespace, **overrides: Any) -> Any:
    """`cls` from the parsed flags of its fields (fields without a flag keep their default;
    a nested config is built from its dotted flags)."""
    nested, values = nested_configs(cls), {}
    for f in fields(cls):
        if f.name in nested:
            parts = {g.name: getattr(args, f"{f.name}.{g.name}") for g in fields(nested[f.name])
                     if hasattr(args, f"{f.name}.{g.name}")}
            if parts:
                values[f.name] = nested[f.name](**{**_default(f).__dict__, **parts})
        elif hasattr(args, f.name):
            values[f.name] = getattr(args, f.name)
    return cls(**{**values, **overrides})


def nest_config(cls: type, config: Mapping[str, Any]) -> dict[str, Any]:
    """A config dict of `cls` with its nested configs as dicts, from either form: nested
    (as `dataclasses.asdict` writes it) or flat (a run written before the field was nested:
    its keys that name a nested config's fields move into it)."""
    nested, out = nested_configs(cls), dict(config)
    own = {f.name for f in fields(cls)}
    for name, sub in nested.items():
        part = out.get(name) or {}
        part = dict(part.__dict__ if is_dataclass(part) else part)
        for g in fields(sub):
            if g.name in out and g.name not in own:
                part.setdefault(g.name, out.pop(g.name))
        out[name] = part
    return out


def config_from_dict(cls: type, config: Mapping[str, Any]) -> Any:
    """`cls` from a config dict in either form nest_config reads."""
    values = nest_config(cls, config)
    for f in fields(cls):
        sub = nested_configs(cls).get(f.name)
        if sub is not None:
            values[f.name] = sub(**{**_default(f).__dict__, **values[f.name]})
    return cls(**values)


def config_flags(cls: type, config: Mapping[str, Any], skip: Iterable[str] = ()) -> list[str]:
    """The flags that give `config` (a dict of `cls`'s fields, nested or flat: nest_config)
    back through add_config_args: the non-default fields, booleans as `--x` / `--no-x`, a
    nested config's as dotted flags; `skip` names fields (dotted for nested ones) to leave out."""
    defaults, skip, config = cls(), set(skip), nest_config(cls, config)
    nested, items = nested_configs(cls), []
    for f in fields(cls):
        if f.name in nested:
            sub_default, given = getattr(defaults, f.name), config[f.name]
            items += [(f"{f.name}.{g.name}", given.get(g.name, getattr(sub_default, g.name)),
                       getattr(sub_default, g.name)) for g in fields(nested[f.name])]
        else:
            items.append((f.name, config.get(f.name, getattr(defaults, f.name)),
                          getattr(defaults, f.name)))
    flags = []
    for name, value, default in items:
        value = tuple(value) if isinstance(value, list) else value  # (a JSON-read tuple)
        if name in skip or value == default:
            continue
        flag = name.replace("_", "-")
        if isinstance(value, bool):
            flags.append(f"--{flag}" if value else f"--no-{flag}")
        elif isinstance(value, tuple):  # a list setting's flag: comma-separated items
            flags.append(f"--{flag} {shlex.quote(','.join(map(str, value)))}")
        else:
            flags.append(f"--{flag} {shlex.quote(str(value))}")
    return flags
