"""Runs an evaluation grid as Ray tasks (or, without --ray-address, here, one cell after
another): Pick&Place methods x skill regimes x seeds x episode chunks, or MiniGrid rooms x
methods x seeds. Resumable: a cell whose report exists is not rerun. Then merges each run's
chunks into one report and writes the tables."""

from __future__ import annotations

import argparse
import json
import os
import shlex
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

from when2ask_manip.atomic import write_json_atomic, write_text_atomic
from when2ask_manip.cli.args import positive_int
from when2ask_manip.minigrid.names import ROOMS
from when2ask_manip.skills.names import SKILL_RULES

# What a cell's subprocess inherits from the driver wherever it runs (a Ray worker node's
# own environment may lack them): headless rendering and the threads of its libraries.
PASSED_ENV = ("MUJOCO_GL", "PYOPENGL_PLATFORM", "OMP_NUM_THREADS", "MKL_NUM_THREADS",
              "LP_NUM_THREADS", "PYTHONPATH", "HF_HUB_OFFLINE")


@dataclass(frozen=True)
class Cell:
    """One evaluate run of the grid: its report `out`, the `run` it is a chunk of (`chunk`:
    its place in that run) and the command that writes it."""

    name: str
    run: str
    chunk: int
    out: str
    command: tuple[str, ...]


def grid_cells(args: argparse.Namespace) -> list[Cell]:
    """Every cell of the grid the flags describe, in a fixed order (the same on any
    backend). Pick&Place: chunk c of seed s covers episodes s + c * chunk ... (evaluate's
    schedule: episode k is reset seed s + k on spec (s + k) mod n), so the chunks of one run
    merge into the run's report; MiniGrid: one cell per room, method and seed."""
    base = [sys.executable, "-m", "when2ask_manip.cli", "evaluate"]
    extra = shlex.split(args.evaluate_args)
    cells_dir = Path(args.out_dir) / "cells"
    out: list[Cell] = []
    methods = args.methods.split(",")
    seeds = [int(s) for s in args.seeds.split(",")]
    if args.rooms:
        for room in args.rooms.split(","):
            for method in methods:
                for seed in seeds:
                    run = f"minigrid-{room}_{method}_s{seed}"
                    path = cells_dir / f"{run}.json"
                    out.append(Cell(run, run, 0, str(path), (
                        *base, "--task", f"minigrid-{room}", "--method", method, "--seed",
                        str(seed), "--episodes", str(args.episodes), *extra,
                        "--json", str(path))))
        return out
    chunk = args.chunk or args.episodes
    starts = list(range(0, args.episodes, chunk))
    for regime in args.regimes.split(","):
        for method in methods:
            for seed in seeds:
                run = f"{regime}_{method}_s{seed}"
                for c, start in enumerate(starts):
                    n = min(chunk, args.episodes - start)
                    name = f"{run}_e{start}-{start + n - 1}"
                    path = cells_dir / f"{name}.json"
                    out.append(Cell(name, run, c, str(path), (
                        *base, "--method", method, "--skill-rules", regime, "--split", "test",
                        "--seed", str(seed + start), "--episodes", str(n), *extra,
                        "--json", str(path))))
    return out


def run_cell(command: tuple[str, ...], out: str, env: dict[str, str]) -> str:
    """Runs one cell's command (its report is written atomically by evaluate); returns `out`,
    or raises with the command's last output lines."""
    proc = subprocess.run(command, env={**os.environ, **env}, capture_output=True, text=True)
    if proc.returncode != 0 or not Path(out).exists():
        tail = "\n".join((proc.stdout + proc.stderr).strip().splitlines()[-15:])
        raise RuntimeError(f"cell {out} failed (exit {proc.returncode}): "
                           f"{shlex.join(command)}\n{tail}")
    return out


def run_cells(cells: list[Cell], ray_address: str = "", cpus_per_cell: float = 1.0) -> None:
    """The cells without a report: as Ray tasks on the cluster at `ray_address` (a task
    whose worker dies is retried by Ray), or here in order."""
    todo = [c for c in cells if not Path(c.out).exists()]
    print(f"{len(cells) - len(todo)} of {len(cells)} cells done; running {len(todo)}"
          + (f" on Ray ({ray_address})" if ray_address else " here"), flush=True)
    env = {k: os.environ[k] for k in PASSED_ENV if k in os.environ}
    for c in todo:
        Path(c.out).parent.mkdir(parents=True, exist_ok=True)
    if not ray_address:
        for c in todo:
            print(f"  {c.name}", flush=True)
            run_cell(c.command, c.out, env)
        return
    from when2ask_manip.ray_pool import connect

    ray = connect(ray_address)
    task = ray.remote(run_cell).options(num_cpus=cpus_per_cell, max_retries=3,
                                        retry_exceptions=False)
    pending = {task.remote(c.command, c.out, env): c for c in todo}
    failed = []
    while pending:
        ready, _ = ray.wait(list(pending), num_returns=1)
        cell = pending.pop(ready[0])
        try:
            ray.get(ready[0])
            print(f"  done {cell.name}", flush=True)
        except Exception as err:  # noqa: BLE001 - reported together at the end
            failed.append(f"{cell.name}: {err}")
    if failed:
        raise RuntimeError(f"{len(failed)} cells failed (rerun to retry them):\n"
                           + "\n".join(failed))


def merge_runs(cells: list[Cell], out_dir: Path) -> dict[str, Path]:
    """Each run's chunks merged into out_dir/runs/<run>.json (results_table.merge_reports)."""
    from when2ask_manip.mediator.results_table import load_report, merge_reports

    runs: dict[str, list[Cell]] = {}
    for c in cells:
        runs.setdefault(c.run, []).append(c)
    out: dict[str, Path] = {}
    for run, parts in runs.items():
        reports = [load_report(Path(c.out)) for c in sorted(parts, key=lambda c: c.chunk)]
        merged = merge_reports(reports) if len(reports) > 1 else reports[0]
        out[run] = out_dir / "runs" / f"{run}.json"
        write_json_atomic(out[run], merged)
    return out


def write_tables(runs: dict[str, Path], out_dir: Path, minigrid: bool) -> list[Path]:
    """Table 2 per skill regime (Pick&Place), or Table 1 (MiniGrid), as markdown files."""
    from when2ask_manip.mediator.results_table import load_report, results_table

    written = []
    if minigrid:
        from when2ask_manip.mediator.tasks.minigrid.table import grid_table

        path = out_dir / "table.md"
        write_text_atomic(path, grid_table([load_report(p) for p in runs.values()]) + "\n")
        return [path]
    by_regime: dict[str, list[Path]] = {}
    for run, path in runs.items():
        by_regime.setdefault(run.split("_", 1)[0], []).append(path)
    for regime, paths in by_regime.items():
        markdown, _ = results_table([load_report(p) for p in paths])
        path = out_dir / f"table_{regime}.md"
        write_text_atomic(path, markdown + "\n")
        written.append(path)
    return written


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--out-dir", type=Path, required=True, help="cells/, runs/ and the tables")
    p.add_argument("--methods", default="hardcoded,always,random,onchange",
                   help="comma-separated evaluate --method names")
    p.add_argument("--regimes", default="habitat", help="comma-separated skill regimes "
                   f"(Pick&Place; of {', '.join(SKILL_RULES)})")
    p.add_argument("--rooms", default="", help="comma-separated MiniGrid rooms (instead of "
                   f"Pick&Place; of {', '.join(ROOMS)})")
    p.add_argument("--seeds", default="0", help="comma-separated evaluation seeds")
    p.add_argument("--episodes", type=positive_int, default=250, help="episodes per run")
    p.add_argument("--chunk", type=positive_int, default=None,
                   help="Pick&Place: episodes per cell (default: the whole run)")
    p.add_argument("--evaluate-args", default="", help="more evaluate flags for every cell, "
                   "e.g. '--actor scripted --num-envs 4 --workers 1'")
    p.add_argument("--ray-address", default="", help="run the cells as Ray tasks on this "
                   "cluster ('auto': the one this machine belongs to, or host:port); "
                   "without it they run here, one after another")
    p.add_argument("--cpus-per-cell", type=float, default=1.0,
                   help="Ray CPUs a cell takes (its evaluate's workers run inside it)")
    p.add_argument("--json", action="store_true", help="one JSON summary as the last line")
    args = p.parse_args()
    bad = [r for r in args.regimes.split(",") if r not in SKILL_RULES]
    bad += [r for r in args.rooms.split(",") if args.rooms and r not in ROOMS]
    if bad:
        p.error(f"unknown regime or room {bad}; regimes {list(SKILL_RULES)}, rooms {list(ROOMS)}")
    cells = grid_cells(args)
    run_cells(cells, args.ray_address, args.cpus_per_cell)
    runs = merge_runs(cells, args.out_dir)
    tables = write_tables(runs, args.out_dir, minigrid=bool(args.rooms))
    summary = {"cells": len(cells), "runs": {k: str(v) for k, v in runs.items()},
               "tables": [str(t) for t in tables]}
    print(json.dumps(summary) if args.json else
          f"{len(cells)} cells, {len(runs)} runs; wrote {', '.join(map(str, tables))}")


if __name__ == "__main__":
    main()
