"""Runs an experiment grid as Ray tasks (or, without --ray-address, here, one cell after
another): Pick&Place methods x skill regimes x seeds x episode chunks, or MiniGrid rooms x
methods x seeds, and with --penalties When2Ask trained per regime (room) x lambda x training
seed, then evaluated like the baselines. Resumable: a finished cell is not rerun, an
interrupted training resumes. Then merges each run's chunks and writes the tables."""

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
from when2ask_manip.config_args import add_config_args, check_fields, config_from_args, setting
from when2ask_manip.mediator.methods import METHODS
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


@dataclass(frozen=True)
class SweepConfig:
    """The grid (the script's flags)."""

    out_dir: Path | None = None  # cells/, runs/ and the tables
    # evaluate --method names
    methods: tuple[str, ...] = setting(("hardcoded", "always", "random", "onchange"),
                                       choices=(*METHODS, "oracle"))
    regimes: tuple[str, ...] = setting(("habitat",), choices=SKILL_RULES)  # skill regimes
    rooms: tuple[str, ...] = setting((), choices=ROOMS)  # MiniGrid rooms (instead of Pick&Place)
    seeds: tuple[int, ...] = setting((0,), low=0)  # evaluation seeds
    episodes: int = setting(250, low=1)  # episodes per run
    chunk: int | None = setting(None, low=1)  # Pick&Place: episodes per cell (None: the run)
    # more evaluate flags for every cell, e.g. '--actor scripted --num-envs 4 --workers 1'
    evaluate_args: str = ""
    # lambdas: train When2Ask per regime (room), lambda and training seed, then evaluate each
    # policy as the methods are (none: nothing trained)
    penalties: tuple[float, ...] = setting((), low=0)
    train_seeds: tuple[int, ...] = setting((0,), low=0)  # with --penalties: training seeds
    # more train-mediator (MiniGrid: train-task-mediator) flags for every training cell, e.g.
    # '--total-steps 131072 --fact-input'
    train_args: str = ""
    # run the cells as Ray tasks on this cluster ('auto': the one this machine belongs to, or
    # host:port); '': here, one after another
    ray_address: str = ""
    cpus_per_cell: float = setting(1.0, above=0)  # Ray CPUs a cell takes (its evaluate's too)
    json: bool = False  # one JSON summary as the last line

    def __post_init__(self) -> None:
        check_fields(self)


def _train_dir(args: SweepConfig, where: str, penalty: float, train_seed: int) -> Path:
    return Path(args.out_dir) / "train" / f"{where}_pen{penalty:g}_t{train_seed}"


def training_cells(args: SweepConfig) -> list[Cell]:
    """One When2Ask training per regime (MiniGrid: room), lambda and training seed; its
    `out` is the run's training.json, written when the run ends, and every command passes
    --resume, so a cell that was stopped (or whose Ray worker died) goes on from its last
    checkpoint."""
    cli = [sys.executable, "-m", "when2ask_manip.cli"]
    extra = shlex.split(args.train_args)
    out = []
    places = [f"minigrid-{r}" for r in args.rooms] if args.rooms else list(args.regimes)
    for where in places:
        for penalty in args.penalties:
            for ts in args.train_seeds:
                d = _train_dir(args, where, penalty, ts)
                if args.rooms:
                    command = (*cli, "train-task-mediator", "--task", where)
                else:
                    command = (*cli, "train-mediator", "--method", "when2ask",
                               "--skill-rules", where)
                out.append(Cell(d.name, "", 0, str(d / "training.json"), (
                    *command, "--penalty", f"{penalty:g}", "--seed", str(ts), "--out-dir",
                    str(d), "--resume", *extra)))
    return out


def grid_cells(args: SweepConfig) -> list[Cell]:
    """Every cell of the grid the flags describe, in a fixed order (the same on any
    backend). Pick&Place: chunk c of seed s covers episodes s + c * chunk ... (evaluate's
    schedule: episode k is reset seed s + k on spec (s + k) mod n), so the chunks of one run
    merge into the run's report; MiniGrid: one cell per room, method and seed."""
    base = [sys.executable, "-m", "when2ask_manip.cli", "evaluate"]
    extra = shlex.split(args.evaluate_args)
    cells_dir = Path(args.out_dir) / "cells"
    out: list[Cell] = []
    seeds = args.seeds

    def variants(where: str) -> list[tuple[str, str, tuple[str, ...]]]:
        """(method, run-name part, extra flags): the methods named, then each trained
        When2Ask (its checkpoint; judged by its most likely action, evaluate's default)."""
        out = [(m, m, ()) for m in args.methods]
        for penalty in args.penalties:
            for ts in args.train_seeds:
                d = _train_dir(args, where, penalty, ts)
                out.append(("when2ask", f"when2ask-pen{penalty:g}-t{ts}",
                            ("--checkpoint", str(d / "asking_policy.pt"))))
        return out

    out: list[Cell] = []
    if args.rooms:
        for room in args.rooms:
            for method, label, flags in variants(f"minigrid-{room}"):
                for seed in seeds:
                    run = f"minigrid-{room}_{label}_s{seed}"
                    path = cells_dir / f"{run}.json"
                    out.append(Cell(run, run, 0, str(path), (
                        *base, "--task", f"minigrid-{room}", "--method", method, *flags,
                        "--seed", str(seed), "--episodes", str(args.episodes), *extra,
                        "--json", str(path))))
        return out
    chunk = args.chunk or args.episodes
    starts = list(range(0, args.episodes, chunk))
    for regime in args.regimes:
        for method, label, flags in variants(regime):
            for seed in seeds:
                run = f"{regime}_{label}_s{seed}"
                for c, start in enumerate(starts):
                    n = min(chunk, args.episodes - start)
                    name = f"{run}_e{start}-{start + n - 1}"
                    path = cells_dir / f"{name}.json"
                    out.append(Cell(name, run, c, str(path), (
                        *base, "--method", method, *flags, "--skill-rules", regime,
                        "--split", "test", "--seed", str(seed + start), "--episodes", str(n),
                        *extra, "--json", str(path))))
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


def run_cells(cells: list[Cell], ray_address: str = "", cpus_per_cell: float = 1.0,
              what: str = "cells") -> None:
    """The cells without a report: as Ray tasks on the cluster at `ray_address` (a task
    whose worker dies is retried by Ray), or here in order."""
    todo = [c for c in cells if not Path(c.out).exists()]
    print(f"{len(cells) - len(todo)} of {len(cells)} {what} done; running {len(todo)}"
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
    if minigrid:  # one table per lambda trained (its When2Ask rows beside the baselines)
        from when2ask_manip.mediator.tasks.minigrid.table import grid_table

        trained = sorted({r.split("_")[1].split("-t")[0] for r in runs if "_when2ask-pen" in r})
        for pen in trained or [""]:
            path = out_dir / (f"table_{pen.removeprefix('when2ask-')}.md" if len(trained) > 1
                              else "table.md")
            chosen = [p for r, p in runs.items()
                      if "_when2ask-pen" not in r or r.split("_")[1].split("-t")[0] == pen]
            write_text_atomic(path, grid_table([load_report(p) for p in chosen]) + "\n")
            written.append(path)
        return written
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
    add_config_args(p, SweepConfig, check_bounds=True, types={"out_dir": Path},
                    required=("out_dir",))
    args = config_from_args(SweepConfig, p.parse_args())
    if not args.methods and not args.penalties:
        p.error("nothing to run: give --methods, --penalties or both")
    trainings, cells = training_cells(args), grid_cells(args)
    if trainings:  # the trained policies first: their evaluation cells read them
        run_cells(trainings, args.ray_address, args.cpus_per_cell, what="trainings")
    run_cells(cells, args.ray_address, args.cpus_per_cell)
    runs = merge_runs(cells, args.out_dir)
    tables = write_tables(runs, args.out_dir, minigrid=bool(args.rooms))
    summary = {"trainings": len(trainings), "cells": len(cells),
               "runs": {k: str(v) for k, v in runs.items()}, "tables": [str(t) for t in tables]}
    print(json.dumps(summary) if args.json else
          f"{len(cells)} cells, {len(runs)} runs; wrote {', '.join(map(str, tables))}")


if __name__ == "__main__":
    main()
