"""The command line shared by the failure-replay scripts: a checkpoint and its eval-skill report."""

from __future__ import annotations

import argparse
import gzip
import json
from pathlib import Path

import torch


def parse_failure_replay_args(skill: str, description: str | None
                              ) -> tuple[argparse.Namespace, dict]:
    """--checkpoint, --report (an `eval-skill --out` report of `skill` on the test split, plain
    or gzipped JSON), --torch-threads, --out -> (the arguments, the report); torch's threads
    are set. A report of another skill or split is a usage error naming what it holds."""
    parser = argparse.ArgumentParser(description=description)
    parser.add_argument("--checkpoint", type=Path, required=True, help=f"a {skill} checkpoint")
    parser.add_argument("--report", type=Path, required=True,
                        help="its eval-skill --out report (.json or .json.gz): the failed "
                             "episodes are traced")
    parser.add_argument("--torch-threads", type=int, default=1)
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()
    torch.set_num_threads(args.torch_threads)
    opener = gzip.open if args.report.suffix == ".gz" else open
    with opener(args.report, "rt") as f:
        report = json.load(f)
    if report["skill"] != skill or report["split"] != "test":
        parser.error(f"--report {args.report}: a {skill} test report is needed, got "
                     f"{report['skill']!r} on {report['split']!r}")
    return args, report


def replay_options(report: dict, episode: dict) -> dict | None:
    """The reset options that replay `episode` of an eval-skill report: its spec, where the
    report ran the one episode schedule; none for a report from before it (its specs were
    drawn by the env's generator, which a reset with the seed alone draws again)."""
    if report.get("schedule") == "episode_schedule":
        return {"spec_index": int(episode["spec_index"])}
    return None
