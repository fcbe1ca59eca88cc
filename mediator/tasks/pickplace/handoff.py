"""The hand-off matrix: each skill's success from its own start distribution beside its success
from where the previous skill of the fixed-order chain actually left the robot."""

from __future__ import annotations

from collections.abc import Sequence

from when2ask_manip.options import TASK_ORDER, Option
from when2ask_manip.stats import wilson_interval

# The skill-env report (eval-skill) that holds each option's own-start episodes.
OPTION_SKILL = {Option.NAVIGATE_TABLE: "navigate", Option.PICK: "pick",
                Option.NAVIGATE_SINK: "navigate", Option.PLACE: "place"}


def _rate(hits: int, n: int) -> dict:
    return {"n": n, "success": hits, "rate": hits / n if n else None,
            "ci95": list(wilson_interval(hits, n))}


def chain_handoffs(records: Sequence[dict]) -> dict[str, dict]:
    """Per option of the chain, from episode records with an `options` trace (fixed order):
    "started": its success over the episodes in which it started (after whatever the previous
    option left), "after_success": over those whose previous option reached its sub-goal."""
    out = {}
    for i, option in enumerate(TASK_ORDER):
        started = after = hits = hits_after = 0
        for r in records:
            trace = r["options"]
            if len(trace) <= i:
                continue
            if trace[i]["option"] != option.value:
                raise ValueError(f"episode seed={r['seed']} ran {trace[i]['option']!r} as option "
                                 f"{i}, not {option.value!r}: not a fixed-order chain record")
            ok = bool(trace[i].get("success"))
            started += 1
            hits += ok
            if i == 0 or trace[i - 1].get("success"):
                after += 1
                hits_after += ok
        out[option.value] = {"started": _rate(hits, started),
                             "after_success": _rate(hits_after, after)}
    return out


def own_start_rates(reports: dict[str, dict]) -> dict[str, dict]:
    """Per option, its success in its skill env (eval-skill reports by skill name; Navigate's
    episodes are split by the option they ran). A skill without a report gets n = 0."""
    out = {}
    for option in TASK_ORDER:
        report = reports.get(OPTION_SKILL[option], {"episodes": []})
        episodes = [e for e in report["episodes"] if e["option"] == option.value]
        out[option.value] = _rate(sum(e["success"] for e in episodes), len(episodes))
    return out


def handoff_matrix(chain_records: Sequence[dict], skill_reports: dict[str, dict]) -> dict:
    """{option: {"own_start", "in_chain", "in_chain_after_success"}} rates."""
    chain = chain_handoffs(chain_records)
    own = own_start_rates(skill_reports)
    return {o.value: {"own_start": own[o.value], "in_chain": chain[o.value]["started"],
                      "in_chain_after_success": chain[o.value]["after_success"]}
            for o in TASK_ORDER}


def matrix_markdown(matrices: dict[str, dict]) -> str:
    """One markdown table; `matrices` maps an actor name to its handoff_matrix."""
    def cell(rate: dict) -> str:
        if not rate["n"]:
            return "– (0)"
        lo, hi = rate["ci95"]
        return f"{100 * rate['rate']:.1f} % [{100 * lo:.0f}, {100 * hi:.0f}] ({rate['n']})"

    head = ["option"]
    for actor in matrices:
        head += [f"{actor}: own start", f"{actor}: in the chain",
                 f"{actor}: after a successful predecessor"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for o in TASK_ORDER:
        row = [o.value]
        for m in matrices.values():
            row += [cell(m[o.value]["own_start"]), cell(m[o.value]["in_chain"]),
                    cell(m[o.value]["in_chain_after_success"])]
        lines.append("| " + " | ".join(row) + " |")
    return "\n".join(lines)
