"""Table 2's rows under a noisy translator beside the clean one: Stage3, interactions, the drop
from the clean translator and McNemar p against the clean run, on the same test episodes."""

from __future__ import annotations

import argparse
import gzip
import json
from dataclasses import dataclass
from pathlib import Path

from when2ask_manip.atomic import write_text_atomic
from when2ask_manip.config_args import add_config_args
from when2ask_manip.mediator.paired_test import paired_test


def _load(path: Path) -> dict:
    opener = gzip.open if path.suffix == ".gz" else open
    with opener(path, "rt") as f:
        return json.load(f)


@dataclass(frozen=True)
class NoiseTableArgs:
    """The script's settings (its flags)."""

    # method=report of the clean translator, e.g. hardcoded=x.json.gz
    clean: tuple[Path, ...] = ()
    noisy: tuple[Path, ...] = ()  # the noisy reports (translator_noise recorded in each)
    out: Path | None = None  # the markdown table


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__)
    add_config_args(p, NoiseTableArgs, types={"clean": Path, "noisy": Path, "out": Path},
                    required=("clean", "noisy", "out"),
                    flag_kwargs={"clean": {"nargs": "+"}, "noisy": {"nargs": "+"}})
    a = p.parse_args()
    clean = {}
    for spec in a.clean:
        method, path = str(spec).split("=", 1)
        clean[method] = _load(Path(path))
    rows = ["| method | p | Stage3 | interactions | minus clean (same episodes) | "
            "only clean / only noisy | McNemar p |", "|---|---|---|---|---|---|---|"]
    for path in a.noisy:
        r = _load(path)
        method = r["method"].split()[0]
        n = len(r["episodes"])
        ref = clean[method]["episodes"][:n]
        s3 = sum(e["stage3"] for e in r["episodes"]) / n
        base = sum(e["stage3"] for e in ref) / n
        test = paired_test(ref, r["episodes"])
        asks = sum(e["interactions"] for e in r["episodes"]) / n
        rows.append(f"| {r['method']} | {r['translator_noise']} | {s3:.1%} | {asks:.2f} | "
                    f"{100 * (s3 - base):+.1f} (clean {base:.1%}) | {test['only_a']} / "
                    f"{test['only_b']} | {test['p_value']:.3g} |")
    write_text_atomic(a.out, "\n".join(rows) + "\n")
    print("\n".join(rows))


if __name__ == "__main__":
    main()
