"""A choice among fixed strings as a GBNF grammar (llama.cpp's constrained decoding), and back."""

from __future__ import annotations

import json
import re

_LITERAL = r'"(?:[^"\\]|\\.)*"'
_CHOICE = re.compile(rf"\s*root\s*::=\s*({_LITERAL}(?:\s*\|\s*{_LITERAL})*)\s*")


def choice_grammar(options: list[str]) -> str:
    """`root ::= "a" | "b" | ...`: the output must be exactly one of `options`."""
    if not options or not all(isinstance(o, str) and o for o in options):
        raise ValueError("a choice grammar needs a non-empty list of non-empty strings")
    return "root ::= " + " | ".join(json.dumps(o) for o in options)


def parse_choice_grammar(grammar: str) -> list[str]:
    """The strings of a grammar written by `choice_grammar` (or any `root ::= "x" | ...`);
    ValueError for any other grammar."""
    match = _CHOICE.fullmatch(grammar) if isinstance(grammar, str) else None
    if match is None:
        raise ValueError("grammar: only a choice among string literals is supported here "
                         '(root ::= "a" | "b" | ...)')
    return [json.loads(lit) for lit in re.findall(_LITERAL, match.group(1))]
