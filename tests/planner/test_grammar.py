"""Choice grammars (GBNF) for llama.cpp's constrained decoding, and serve-llm's reading of them."""

from __future__ import annotations

import pytest

from when2ask_manip.options import Option
from when2ask_manip.planner.grammar import choice_grammar, parse_choice_grammar


def test_a_choice_grammar_round_trips_the_option_names():
    names = [o.value for o in Option]
    grammar = choice_grammar(names)
    assert grammar == ('root ::= "Navigate(table)" | "Pick(apple)" | "Navigate(sink)" | '
                       '"Place(apple, sink)"')
    assert parse_choice_grammar(grammar) == names
    assert parse_choice_grammar(choice_grammar(['say "hi"', "a\\b"])) == ['say "hi"', "a\\b"]


@pytest.mark.parametrize("grammar", ["root ::= [a-z]+", 'root ::= "a" "b"', "", None, 5,
                                     'other ::= "a"'])
def test_other_grammars_are_refused(grammar):
    with pytest.raises(ValueError, match="only a choice among string literals"):
        parse_choice_grammar(grammar)
    with pytest.raises(ValueError, match="non-empty"):
        choice_grammar([])
