"""The candidates' token tree: which tokens a query reads, who attends to whom, and the scores."""

import math

import pytest
import torch

from when2ask_manip.planner.option_tree import build_tree

QUERY = [7, 8, 9]
# Two answers share their first two tokens, one stands alone; 0 closes an answer.
ANSWERS = [[1, 2, 3, 0], [4, 0], [1, 2, 5, 6, 0]]


def test_branch_reads_only_where_the_answers_part_ways():
    tree = build_tree(QUERY, ANSWERS, "branch")
    # The query's last token chooses 1 or 4; after [1, 2] the tree chooses 3 or 5. The shared
    # [1, 2] is read once; nothing after a choice is read.
    assert tree.tokens == [7, 8, 9, 1, 2]
    assert tree.parents == [-1, 0, 1, 2, 3]
    assert tree.depths == [0, 1, 2, 3, 4]
    assert tree.rows == [2, 4]
    assert tree.row_choices == [[1, 4], [3, 5]]
    assert tree.columns == [1, 3, 4, 5]
    assert tree.paths == [[(0, 1), (1, 3)], [(0, 4)], [(0, 1), (1, 5)]]


def test_sequence_reads_every_answer_token_but_the_last():
    tree = build_tree(QUERY, ANSWERS, "sequence")
    assert tree.tokens == [7, 8, 9, 1, 4, 2, 3, 5, 6]  # [1, 2] once; no closing 0 is fed
    assert tree.rows == [2, 3, 4, 5, 6, 7, 8]
    assert tree.columns is None
    assert all(len(path) == len(a) for path, a in zip(tree.paths, ANSWERS, strict=True))
    # Each answer token sits at its own depth after the query, under its own predecessor.
    for i in range(3, len(tree.tokens)):
        assert tree.depths[i] == tree.depths[tree.parents[i]] + 1


def test_attention_follows_ancestors_only():
    tree = build_tree(QUERY, ANSWERS, "sequence")
    allowed = tree.allowed()
    four, three = tree.tokens.index(4), tree.tokens.index(3)
    assert allowed[four, :3].all() and allowed[four, four]
    assert not allowed[four, tree.tokens.index(1)]  # another candidate's token
    assert not allowed[three, four] and allowed[three, tree.tokens.index(2)]
    assert not allowed[2, 3:].any()  # the query never sees an answer


def test_branch_scores_are_a_distribution_over_the_candidates():
    tree = build_tree(QUERY, ANSWERS, "branch")
    torch.manual_seed(0)
    logits = torch.randn(len(tree.rows), len(tree.columns))
    scores = tree.scores(logits)
    assert sum(math.exp(s) for s in scores) == pytest.approx(1.0, abs=1e-6)
    # The lone answer's score is its share of the first choice only.
    first = torch.log_softmax(logits[0, [0, 2]], -1)  # columns 1 and 4
    assert scores[1] == pytest.approx(float(first[1]))


def test_a_candidate_that_prefixes_another_parts_at_its_closing_token():
    tree = build_tree(QUERY, [[1, 0], [1, 2, 0]], "branch")
    assert tree.row_choices == [[0, 2]] and tree.tokens == [*QUERY, 1]


def test_a_single_candidate_needs_no_row_under_branch_scoring():
    tree = build_tree(QUERY, [[1, 2, 0]], "branch")
    assert tree.rows == [] and tree.tokens == QUERY
    assert tree.scores(torch.zeros(0, 0)) == [0.0]


@pytest.mark.parametrize("answers, scoring, match", [
    ([[1, 0]], "greedy", "scoring='greedy'"),
    ([[1, 0], [1, 0]], "branch", "same tokens"),
    ([[1, 0], []], "branch", "non-empty"),
])
def test_bad_trees_are_refused(answers, scoring, match):
    with pytest.raises(ValueError, match=match):
        build_tree(QUERY, answers, scoring)
