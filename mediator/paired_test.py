"""The paired comparison of two methods on the same episodes: McNemar's exact test."""

from __future__ import annotations

from math import comb, sqrt


def mcnemar_exact(only_a: int, only_b: int) -> float:
    """Two-sided exact McNemar p-value from the discordant pairs: episodes that only method
    A solved (`only_a`) and that only B solved (`only_b`); concordant episodes carry no
    information about the difference. Under H0 the discordant pairs split 50/50."""
    for name, v in (("only_a", only_a), ("only_b", only_b)):
        if isinstance(v, bool) or not isinstance(v, int) or v < 0:
            raise ValueError(f"{name}={v!r} is not allowed; it must be a count (int >= 0)")
    n = only_a + only_b
    if n == 0:
        return 1.0
    tail = sum(comb(n, k) for k in range(min(only_a, only_b) + 1)) / 2**n
    return min(1.0, 2.0 * tail)


def paired_test(a: list[dict], b: list[dict], key: str = "stage3") -> dict:
    """McNemar's exact test of `key` between two evaluations of the same episodes (records
    in episode order, matched by seed and, where they have one, Pick&Place's spec): the
    discordant counts and the p-value."""
    if len(a) != len(b):
        raise ValueError(f"the evaluations have {len(a)} and {len(b)} episodes; a paired test "
                         "needs the same episodes")
    only_a = only_b = 0
    for ra, rb in zip(a, b, strict=True):
        if (ra["seed"], ra.get("spec_index")) != (rb["seed"], rb.get("spec_index")):
            raise ValueError(f"episode (seed {ra['seed']}, spec {ra.get('spec_index')}) is "
                             f"paired with (seed {rb['seed']}, spec {rb.get('spec_index')})")
        only_a += bool(ra[key]) and not rb[key]
        only_b += bool(rb[key]) and not ra[key]
    return {"key": key, "episodes": len(a), "only_a": only_a, "only_b": only_b,
            "p_value": mcnemar_exact(only_a, only_b)}


def paired_difference(a: list[dict], b: list[dict], key: str = "stage3") -> dict:
    """A's rate minus B's on the same episodes, with a 95 % Wald interval that uses the
    pairing (only the discordant episodes vary): {"diff", "ci95", "only_a", "only_b", n}."""
    test = paired_test(a, b, key)
    n, x, y = test["episodes"], test["only_a"], test["only_b"]
    if n == 0:
        raise ValueError("no episodes to compare")
    diff = (x - y) / n
    se = sqrt(max(0.0, x + y - (x - y) ** 2 / n)) / n
    return {**test, "diff": diff, "ci95": (diff - 1.96 * se, diff + 1.96 * se)}
