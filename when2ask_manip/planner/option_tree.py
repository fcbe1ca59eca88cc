"""The candidate answers as one token tree after the query, so one forward pass scores them all."""

from __future__ import annotations

from dataclasses import dataclass

import torch

SCORINGS = ("branch", "sequence")


@dataclass(frozen=True)
class OptionTree:
    """The query's tokens followed by the candidates' shared token trie, in sequence order.

    A candidate's score is the sum, over the trie nodes on its path that have a row, of the
    log-probability of its next token there:
    - "sequence": every node has a row and the softmax runs over the whole vocabulary, so the
      score is the candidate's full log-likelihood (its answer suffix included);
    - "branch": only nodes where the candidates part ways have a row, and the softmax runs over
      the tokens that continue some candidate there (what guided decoding masks to). The
      scores are then the log-probabilities of a distribution over the candidates, and a
      query needs the vocabulary projection of a handful of tokens instead of all of them.
    """

    tokens: list[int]  # (n,) the query, then the trie nodes that the rows need
    parents: list[int]  # (n,) each token's predecessor in the tree (-1 for the first)
    depths: list[int]  # (n,) position after the prompt prefix
    rows: list[int]  # sequence indices whose next-token distribution is read
    row_choices: list[list[int] | None]  # per row: the allowed next tokens (None: the vocabulary)
    paths: list[list[tuple[int, int]]]  # per candidate: (row number, next token) it scores

    @property
    def columns(self) -> list[int] | None:
        """Vocabulary ids the rows need (None: all of them)."""
        if any(c is None for c in self.row_choices):
            return None
        return sorted({t for c in self.row_choices for t in c})  # type: ignore[union-attr]

    def allowed(self) -> torch.Tensor:
        """(n, n) bool: token i attends to token j iff j is i itself or one of its ancestors."""
        n = len(self.tokens)
        allowed = torch.zeros(n, n, dtype=torch.bool)
        for i, parent in enumerate(self.parents):
            if parent >= 0:
                allowed[i] = allowed[parent]
            allowed[i, i] = True
        return allowed

    def scores(self, logits: torch.Tensor) -> list[float]:
        """Each candidate's score from the logits (len(rows), vocab or len(columns)) of the
        rows, in the order of `columns` when that is not None."""
        columns = self.columns
        where = {t: k for k, t in enumerate(columns)} if columns is not None else None
        logp: list[dict[int, float] | torch.Tensor] = []
        for r, choices in enumerate(self.row_choices):
            if choices is None:
                logp.append(torch.log_softmax(logits[r].float(), -1))
            else:
                values = torch.log_softmax(logits[r, [where[t] for t in choices]].float(), -1)
                logp.append(dict(zip(choices, values.tolist(), strict=True)))
        return [float(sum(float(logp[r][t]) for r, t in path)) for path in self.paths]


def build_tree(query: list[int], answers: list[list[int]], scoring: str = "branch"
               ) -> OptionTree:
    """The tree of `answers` (token ids, each ending with the answer suffix) after `query`."""
    if scoring not in SCORINGS:
        raise ValueError(f"scoring={scoring!r}; allowed: {SCORINGS}")
    if not query or not answers or any(not a for a in answers):
        raise ValueError("a query and non-empty candidate answers are needed")
    if len({tuple(a) for a in answers}) != len(answers):
        raise ValueError("two candidates have the same tokens: no score can tell them apart")
    children: dict[tuple[int, ...], list[int]] = {}
    for a in answers:
        for j, token in enumerate(a):
            kids = children.setdefault(tuple(a[:j]), [])
            if token not in kids:
                kids.append(token)
    if scoring == "sequence":
        read = list(children)  # every node that predicts a token of some candidate
    else:
        read = [p for p, kids in children.items() if len(kids) > 1]
    # The sequence holds every node on the way to a read node (the empty one is the query's
    # last token), breadth first so that parents come before children.
    nodes = sorted({p[:j] for p in read for j in range(1, len(p) + 1)}, key=lambda p: (len(p), p))
    index = {(): len(query) - 1}
    tokens, parents = list(query), list(range(-1, len(query) - 1))
    depths = list(range(len(query)))
    for p in nodes:
        index[p] = len(tokens)
        tokens.append(p[-1])
        parents.append(index[p[:-1]])
        depths.append(len(query) + len(p) - 1)
    read.sort(key=lambda p: index[p])
    row_of = {p: r for r, p in enumerate(read)}
    paths = [[(row_of[tuple(a[:j])], t) for j, t in enumerate(a) if tuple(a[:j]) in row_of]
             for a in answers]
    return OptionTree(tokens, parents, depths, [index[p] for p in read],
                      [None if scoring == "sequence" else children[p] for p in read], paths)
