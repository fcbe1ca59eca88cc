"""The MiniGrid Table 1 experiment: per room, the asking policy trained with several seeds,
all four methods on the 100 test episodes per seed, the table and the learning curves."""

from __future__ import annotations

import json
from dataclasses import dataclass, replace
from pathlib import Path

from when2ask_manip.atomic import save_figure_atomic, write_json_atomic, write_text_atomic
from when2ask_manip.config_args import check_fields, setting
from when2ask_manip.mediator.evaluate import evaluate
from when2ask_manip.mediator.methods import ASK_ON_TERMINATION, make_policy
from when2ask_manip.mediator.task_env import TaskVecEnv
from when2ask_manip.mediator.task_train import TrainTaskConfig, train_task_mediator
from when2ask_manip.mediator.tasks.minigrid.table import METHOD_ORDER, grid_table
from when2ask_manip.mediator.tasks.minigrid.task import (
    MiniGridTask,
    grid_planner,
    shipped_grid_policy,
)
from when2ask_manip.minigrid.names import OPTIONS_VERSIONS, ROOMS


@dataclass(frozen=True)
class Table1Config:
    """The whole experiment."""

    rooms: tuple[str, ...] = setting(ROOMS, choices=ROOMS)  # the rooms to run
    # the scripted options' version (MiniGridTask's GridSkill; 1: as Table 1 was measured,
    # 2 in its own out_dir)
    options_version: int = setting(1, choices=OPTIONS_VERSIONS)
    seeds: tuple[int, ...] = setting((0, 1, 2, 3, 4), low=0)  # training seeds (the paper: 5)
    episodes: int = setting(100, low=1)  # test episodes per seed
    train: TrainTaskConfig = TrainTaskConfig()  # per run; task, seed and out_dir are set here
    out_dir: str = "results/minigrid"  # runs/, the evaluate JSONs, table.md, curves PNGs

    def __post_init__(self) -> None:
        check_fields(self)


def train_minigrid(config: TrainTaskConfig) -> dict:
    """`train-task-mediator`: one asking-policy training in the MiniGrid room `config.task`
    names (minigrid-<room>[-v2]), with the tuned MiniGrid planner; returns its training.json."""
    task = MiniGridTask.from_name(config.task)
    planner = grid_planner(task, threads=config.engine.torch_threads)
    return train_task_mediator(config, task, planner)


def run_table1(config: Table1Config, log=print) -> str:
    """Trains what is missing (resuming interrupted runs), evaluates what is missing, writes
    table.md and <room>_curves.png; returns the table."""
    out = Path(config.out_dir)
    reports = []
    for room in config.rooms:
        task = MiniGridTask(room, options_version=config.options_version)
        planner = grid_planner(task, threads=config.train.engine.torch_threads)
        for seed in config.seeds:
            run = out / "runs" / f"{room}_seed{seed}"
            train = replace(config.train, task=task.name, seed=seed, out_dir=str(run),
                            resume=True)
            if not (run / "training.json").is_file():
                meta = train_task_mediator(train, task, planner)
                log(f"{room} seed {seed}: trained {meta['steps']} steps in "
                    f"{meta['wall_time_s']:.0f} s")
            for method in METHOD_ORDER:
                path = out / room / f"{method}_seed{seed}.json"
                if path.is_file():
                    reports.append(json.loads(path.read_text()))
                    continue
                checkpoint = run / "asking_policy.pt" if method == "when2ask" else None
                # sampled, as Table 1's records were made (the MiniGrid issue moves it to
                # the argmax with the sampled beside it)
                policy = make_policy(method, seed, checkpoint, deterministic=False)
                env = TaskVecEnv(task, planner, replace(
                    train.mediator, ask_on_termination=method in ASK_ON_TERMINATION),
                    engine=train.engine)
                try:
                    report = evaluate(env, policy, config.episodes, seed, progress=False)
                finally:
                    env.close()
                report["planner"] = planner.describe()
                report["ask_on_termination"] = env.config.ask_on_termination
                path.parent.mkdir(parents=True, exist_ok=True)
                write_json_atomic(path, report)
                reports.append(report)
                s = report["summary"]
                log(f"{room} seed {seed} {method}: success {s['success']['mean']:.0%} "
                    f"interactions {s['interactions']['mean']:.2f}")
        plot_room_curves(room, [out / "runs" / f"{room}_seed{s}" for s in config.seeds],
                         out / f"{room}_curves.png")
    table = grid_table(reports)
    write_text_atomic(out / "table.md", table + "\n")
    return table


def ship_policies(config: Table1Config, seed: int = 0) -> list[Path]:
    """Copies each room's asking policy of training seed `seed` to
    assets/checkpoints/minigrid/<room>.pt (what `evaluate --task ... --method when2ask` loads
    by default), with a JSON of its training run and its test summary."""
    import shutil

    shipped = []
    for room in config.rooms:
        run = Path(config.out_dir) / "runs" / f"{room}_seed{seed}"
        report = Path(config.out_dir) / room / f"when2ask_seed{seed}.json"
        if not (run / "asking_policy.pt").is_file() or not report.is_file():
            raise FileNotFoundError(f"{run} has no trained, evaluated policy; run the experiment "
                                    "first")
        dest = shipped_grid_policy(room, config.options_version)
        dest.parent.mkdir(parents=True, exist_ok=True)
        tmp = dest.with_name(f".{dest.name}.tmp")
        shutil.copyfile(run / "asking_policy.pt", tmp)
        tmp.replace(dest)
        write_json_atomic(dest.with_suffix(".json"), {
            "checkpoint": dest.name, "room": room, "training": json.loads(
                (run / "training.json").read_text()),
            "test_100_episodes": json.loads(report.read_text())["summary"]})
        shipped.append(dest)
    return shipped


def plot_room_curves(room: str, runs: list[Path], path: Path) -> None:
    """Interactions and success per training episode against PPO iterations (rollouts), one
    line per seed and their mean (the paper's Figs. 2-3)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    curves = [json.loads((r / "curves.json").read_text()) for r in runs
              if (r / "curves.json").is_file()]
    if not curves:
        return
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.5))
    for ax, key, label in ((axes[0], "interactions", "interactions / episode"),
                           (axes[1], "success", "success rate")):
        n = min(len(c) for c in curves)
        for c in curves:
            ax.plot([p[key] for p in c], color="0.75", linewidth=0.8)
        ax.plot(np.mean([[p[key] for p in c[:n]] for c in curves], axis=0), color="tab:red",
                label=f"mean of {len(curves)} seeds")
        ax.set(xlabel="PPO iteration (rollout)", ylabel=label)
        ax.legend()
    fig.suptitle(f"MiniGrid {room}: When2Ask's asking policy during training", fontsize=9)
    fig.tight_layout()
    save_figure_atomic(fig, path)
