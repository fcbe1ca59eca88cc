"""The paper's Table 2 (stage success and interactions per method) from evaluate's JSON files."""

from __future__ import annotations

import csv
import gzip
import io
import json
from collections import Counter
from pathlib import Path

from when2ask_manip.mediator.methods import BASELINES
from when2ask_manip.mediator.paired_test import paired_test

# The paired test compares each method with these, on Stage3: Hard-coded (the paper's
# reference) and OnChange (the cheap rule a learned policy must beat).
REFERENCES = ("hardcoded", "onchange")
REFERENCE = REFERENCES[0]
# The baselines whose union is the best-of headroom row: every rule baseline (no lookahead,
# no training).
BEST_OF_METHODS = BASELINES


SUMMARY_KEYS = ("stage1_success", "stage2_success", "stage3_success", "interactions", "steps",
                "llm_wall_s")
TASK_SUMMARY_KEYS = ("success", "interactions", "steps", "llm_wall_s")  # MiniGrid reports


def load_report(path: Path) -> dict:
    """One `evaluate --json` file (or its gzip, `.json.gz`, as records ship), checked: a
    ValueError naming the file and what is wrong."""
    path = Path(path)
    if path.is_dir():
        raise ValueError(f"{path} is a directory; give evaluate --json result files")
    if not path.is_file():
        raise FileNotFoundError(f"result file {path} does not exist")
    try:
        raw = gzip.decompress(path.read_bytes()) if path.suffix == ".gz" else path.read_bytes()
        report = json.loads(raw)
    except (json.JSONDecodeError, UnicodeDecodeError, gzip.BadGzipFile, EOFError) as err:
        raise ValueError(f"{path} is not JSON ({err})") from err
    if not isinstance(report, dict):
        raise ValueError(f"{path} holds a JSON {type(report).__name__}, not an evaluate report")
    missing = [k for k in ("method", "episodes", "summary") if k not in report]
    summary = report.get("summary")
    if not missing and isinstance(summary, dict):
        keys = TASK_SUMMARY_KEYS if str(report.get("task", "")).startswith("minigrid-") \
            else SUMMARY_KEYS
        missing = [f"summary.{k}" for k in keys if k not in summary]
    if missing or not isinstance(report["episodes"], list):
        raise ValueError(f"{path} is not an evaluate --json report: missing "
                         f"{missing or ['a list of episodes']}")
    return report


def _rate(summary: dict, key: str) -> str:
    lo, hi = summary[key]["ci95"]
    return f"{100 * summary[key]['mean']:.1f} % [{100 * lo:.0f}, {100 * hi:.0f}]"


def row_labels(reports: list[dict]) -> list[str]:
    """Each report's method; a method given more than once (e.g. several training seeds) is
    told apart by its checkpoint's folder (else its position)."""
    counts: dict[str, int] = {}
    for r in reports:
        counts[r["method"]] = counts.get(r["method"], 0) + 1
    out = []
    for k, r in enumerate(reports):
        if counts[r["method"]] == 1:
            out.append(r["method"])
        else:
            ckpt = r.get("checkpoint")
            out.append(f"{r['method']} ({Path(ckpt).parent.name if ckpt else f'#{k + 1}'})")
    return out


def best_of(reports: list[dict]) -> dict | None:
    """The best-of headroom row: an episode reaches a stage if any baseline's run of it did
    (BEST_OF_METHODS present among `reports`, matched by seed and spec). None with fewer than
    two such reports. Interactions are not a method's here: the row carries none."""
    runs = [r for r in reports if r["method"] in BEST_OF_METHODS]
    if len(runs) < 2:
        return None
    episodes = [{**e, "interactions": 0.0, "steps": 0.0, "llm_wall_s": 0.0}
                for e in union_episodes([r["episodes"] for r in runs],
                                        ("stage1", "stage2", "stage3"))]
    from when2ask_manip.mediator.evaluate import summarize_episodes

    return {"method": "best-of", "episodes": episodes, "summary": summarize_episodes(episodes),
            "of": [r["method"] for r in runs], "skill_rules": runs[0].get("skill_rules")}


def union_episodes(runs: list[list[dict]], measures: tuple[str, ...]) -> list[dict]:
    """The episodes every run ran (by seed and spec, in the first run's order), each
    measure true where any run's was: the best-of row of either task's table."""
    by_run = [{_episode_key(e): e for e in episodes} for episodes in runs]
    keys = [k for k in (_episode_key(e) for e in runs[0]) if all(k in m for m in by_run)]
    return [{"seed": k[0], "spec_index": k[1],
             **{m: any(bool(run[k][m]) for run in by_run) for m in measures}} for k in keys]


def _episode_key(e: dict) -> tuple:
    return e["seed"], e.get("spec_index")


def matched(a: list[dict], b: list[dict]) -> tuple[list[dict], list[dict]]:
    """The episodes two evaluations share (by seed and spec), in a's order."""
    index = {_episode_key(e): e for e in b}
    pairs = [(e, index[_episode_key(e)]) for e in a if _episode_key(e) in index]
    return [x for x, _ in pairs], [y for _, y in pairs]


def results_table(reports: list[dict]) -> tuple[str, str]:
    """(Markdown, CSV) with one row per method: Stage1/2/3 success with 95 % intervals,
    interactions, steps and LLM wall time per episode; with Hard-coded (and OnChange) among
    them, each method's McNemar exact p-value on Stage3 against each, on the episodes both
    ran; with two or more baselines, the best-of headroom row."""
    union = best_of(reports)
    if union is not None and not any(r["method"] == "best-of" for r in reports):
        reports = [*reports, union]
    header = ["method", "episodes", "Stage1", "Stage2", "Stage3", "interactions", "steps",
              "LLM s/episode"]
    refs = [next((r for r in reports if r["method"] == m), None) for m in REFERENCES]
    refs = [(m, r) for m, r in zip(REFERENCES, refs, strict=True) if r is not None]
    header += [f"Stage3 p vs {m}" for m, _ in refs]
    rows = []
    for r, label in zip(reports, row_labels(reports), strict=True):
        s = r["summary"]
        headroom = r["method"] == "best-of"
        if s["stage1_success"]["mean"] == 0:  # nothing to rate: say so, not "0 %" as a result
            stages = [f"no episode reached Stage1 (of {len(r['episodes'])}; upper 95 % "
                      f"bound {100 * s['stage1_success']['ci95'][1]:.0f} %)", "–", "–"]
        else:
            stages = [_rate(s, k) for k in ("stage1_success", "stage2_success",
                                            "stage3_success")]
        row = [label, str(len(r["episodes"])), *stages,
               "–" if headroom else f"{s['interactions']['mean']:.2f}",
               "–" if headroom else f"{s['steps']['mean']:.0f}",
               "–" if headroom else f"{s['llm_wall_s']['mean']:.2f}"]
        row += [_p_value(r, ref) for _, ref in refs]
        rows.append(row)
    rows += [_runs_row(runs, refs, len(header)) for runs in _repeated_methods(reports)]
    md = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    md += ["| " + " | ".join(row) + " |" for row in rows]
    rules = sorted({str(r.get("skill_rules")) for r in reports if r.get("skill_rules")})
    md += ["", "Brackets: 95 % Wilson intervals over the episodes."
           + (f" Skill regime: {', '.join(rules)}." if rules else "")
           + (" best-of: an episode counts if any of "
              f"{', '.join(union['of'])} reached the stage in it (a headroom row, not a "
              "method)." if union is not None else "")
           + (f" p: McNemar's exact test on Stage3 against {' and '.join(m for m, _ in refs)} "
              "on the episodes both ran (episodes only this method / only the reference "
              "reached Stage3)." if refs else "")
           + (" A method's N runs (training seeds): the mean over its runs, the range of "
              "its runs in parentheses, and the largest of its runs' p." if
              _repeated_methods(reports) else "")]
    return "\n".join(md), _csv(reports, refs)


def _repeated_methods(reports: list[dict]) -> list[list[dict]]:
    """The reports of each method evaluated more than once (several training seeds), in
    first-appearance order."""
    by_method: dict[str, list[dict]] = {}
    for r in reports:
        by_method.setdefault(r["method"], []).append(r)
    return [runs for runs in by_method.values() if len(runs) > 1]


def _runs_row(runs: list[dict], refs: list[tuple[str, dict]], width: int) -> list[str]:
    """One row for a method's runs: each rate's mean over them and their range, the mean
    interactions and steps (their range), and the largest p against each reference."""
    def spread(values: list[float], fmt: str) -> str:
        return (f"{fmt.format(sum(values) / len(values))} "
                f"({fmt.format(min(values))}-{fmt.format(max(values))})")

    sizes = sorted({len(r["episodes"]) for r in runs})
    cells = [f"{runs[0]['method']}: {len(runs)} runs",
             f"{sizes[0]} each" if len(sizes) == 1 else "/".join(map(str, sizes))]
    for k in ("stage1_success", "stage2_success", "stage3_success"):
        cells.append(spread([100 * r["summary"][k]["mean"] for r in runs], "{:.1f}") + " %")
    for k, fmt in (("interactions", "{:.2f}"), ("steps", "{:.0f}"), ("llm_wall_s", "{:.2f}")):
        cells.append(spread([r["summary"][k]["mean"] for r in runs], fmt))
    for _, ref in refs:
        tests = [_test(r, ref) for r in runs]
        cells.append("n/a" if any(t is None for t in tests) else
                     f"largest {max(t['p_value'] for t in tests):.3g}")
    return cells + [""] * (width - len(cells))


def _csv(reports: list[dict], refs: list[tuple[str, dict]]) -> str:
    """The same table with every number in its own column (rates in [0, 1])."""
    header = ["method", "episodes", "skill_rules"]
    for k in (1, 2, 3):
        header += [f"stage{k}", f"stage{k}_ci95_low", f"stage{k}_ci95_high"]
    header += ["interactions", "steps", "llm_s_per_episode"]
    for m, _ in refs:
        header += [f"stage3_p_vs_{m}", f"stage3_only_this_vs_{m}", f"stage3_only_{m}"]
    buf = io.StringIO()
    writer = csv.writer(buf)
    writer.writerow(header)
    for r, label in zip(reports, row_labels(reports), strict=True):
        s = r["summary"]
        row: list = [label, len(r["episodes"]), r.get("skill_rules", "")]
        for k in (1, 2, 3):
            rate = s[f"stage{k}_success"]
            row += [rate["mean"], *rate["ci95"]]
        if r["method"] == "best-of":
            row += ["", "", ""]
        else:
            row += [s["interactions"]["mean"], s["steps"]["mean"], s["llm_wall_s"]["mean"]]
        for _, ref in refs:
            test = _test(r, ref)
            row += ["", "", ""] if test is None else [test["p_value"], test["only_a"],
                                                       test["only_b"]]
        writer.writerow(row)
    return buf.getvalue()


def _test(report: dict, reference: dict) -> dict | None:
    if report is reference:
        return None
    a, b = matched(report["episodes"], reference["episodes"])
    if not a:
        return None
    return paired_test(a, b)


def _p_value(report: dict, reference: dict) -> str:
    """McNemar's exact p on Stage3 (the episodes both ran), '-' for the reference itself,
    'n/a' for evaluations of other episodes."""
    if report is reference:
        return "-"
    test = _test(report, reference)
    if test is None:
        return "n/a (other episodes)"
    shared = "" if test["episodes"] == len(report["episodes"]) == len(reference["episodes"]) \
        else f", {test['episodes']} shared"
    return f"{test['p_value']:.3g} ({test['only_a']} vs {test['only_b']}{shared})"


def ends_table(reports: dict[str, dict]) -> str:
    """Episode ends (success, each option's time-out, a drop, ...) per method."""
    counts = {m: Counter(e["end"] for e in r["episodes"]) for m, r in reports.items()}
    ends = sorted({e for c in counts.values() for e in c}, key=lambda e: (e != "success", e))
    lines = ["| end | " + " | ".join(counts) + " |", "|---" * (len(counts) + 1) + "|"]
    lines += [f"| {end} | " + " | ".join(str(c[end]) for c in counts.values()) + " |"
              for end in ends]
    return "\n".join(lines)


# Keys a report's parts may differ in: the seed range, its episodes and the counts summed,
# and how the engine ran them (its records do not depend on it: tests/mediator/test_vec_env).
_MAY_DIFFER = ("seed", "episodes", "summary", "engine")


# Report fields evaluate added after some records were written, with the value those runs had.
ADDED_LATER = {"translator_noise": 0.0, "translator_phrasing": "vocabulary"}


def merge_reports(parts: list[dict]) -> dict:
    """One report from evaluations of the same method and settings over consecutive episode
    ranges (`evaluate --seed 100 --episodes 150` extends a 100-episode run to 250): the
    episodes in seed order, the summary recomputed, the planner's and oracle's counts summed.
    A ValueError names the key the parts disagree on, or the episodes missing or run twice."""
    if not parts:
        raise ValueError("no reports to merge")
    # settings added to the reports later: a report without one ran at its default
    parts = [{**ADDED_LATER, **p} for p in parts]
    first = parts[0]
    for k, part in enumerate(parts[1:], start=1):
        for key in sorted(set(first) | set(part)):
            same = first.get(key) == part.get(key)
            if key in ("planner", "oracle") and isinstance(first.get(key), dict):
                same = _settings(first[key]) == _settings(part.get(key) or {})
            if key not in _MAY_DIFFER and not same:
                raise ValueError(f"report {k} differs from report 0 in {key!r}: "
                                 f"{part.get(key)!r} against {first.get(key)!r}; only runs "
                                 "of the same method and settings merge")
    episodes = sorted((e for p in parts for e in p["episodes"]), key=lambda e: e["seed"])
    seeds = [e["seed"] for e in episodes]
    twice = sorted({s for s in seeds if seeds.count(s) > 1})
    if twice:
        raise ValueError(f"episode seeds {twice[:5]} are in more than one report")
    expected = list(range(seeds[0], seeds[0] + len(seeds)))
    if seeds != expected:
        gaps = sorted(set(expected) - set(seeds))
        raise ValueError(f"episode seeds {gaps[:5]} are missing: the parts must cover one "
                         f"range of seeds ({seeds[0]}..{seeds[-1]})")
    from when2ask_manip.mediator.evaluate import summarize_episodes

    merged = {**first, "seed": seeds[0], "episodes": episodes,
              "summary": summarize_episodes(episodes),
              "parts": [{"seed": p["seed"], "episodes": len(p["episodes"]),
                         **({"engine": p["engine"]} if "engine" in p else {})} for p in parts]}
    for key in ("planner", "oracle"):
        if isinstance(first.get(key), dict):  # (Never's planner is None)
            merged[key] = {f: (sum(p[key][f] for p in parts)
                               if isinstance(v, (int, float)) and f != "check_every" else v)
                           for f, v in first[key].items()}
    return merged


def _settings(counts: dict) -> dict:
    """The fields of a planner or oracle record that name settings, not counts."""
    return {f: v for f, v in counts.items()
            if not isinstance(v, (int, float)) or f == "check_every"}
