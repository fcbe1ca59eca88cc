"""The paper's Table 1 on MiniGrid: trains When2Ask per room and seed (resuming), evaluates
Hard-coded, Always, Random and When2Ask on the 100 test episodes per seed, writes the table
and the learning curves under --out-dir."""

from __future__ import annotations

import argparse

from when2ask_manip.config_args import add_config_args, config_from_args
from when2ask_manip.mediator.task_train import TrainTaskConfig
from when2ask_manip.mediator.tasks.minigrid.experiment import (
    Table1Config,
    run_table1,
    ship_policies,
)
from when2ask_manip.minigrid.names import OPTIONS_VERSIONS, ROOMS


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--rooms", default=",".join(ROOMS), help="comma-separated rooms")
    p.add_argument("--seeds", default="0,1,2,3,4", help="comma-separated training seeds")
    p.add_argument("--episodes", type=int, default=100, help="test episodes per seed")
    p.add_argument("--out-dir", default="results/minigrid")
    p.add_argument("--options-version", type=int, choices=OPTIONS_VERSIONS, default=1,
                   help="the scripted options' version (mediator/tasks/minigrid/"
                        "options.py: GridSkill; 1: as Table 1 was measured)")
    p.add_argument("--ship", action="store_true",
                   help="then ship each room's seed-0 policy to assets/checkpoints/minigrid/")
    add_config_args(p.add_argument_group("training (per room and seed)"), TrainTaskConfig,
                    exclude=("task", "seed", "out_dir", "resume"))
    a = p.parse_args()
    rooms = tuple(r for r in a.rooms.split(",") if r)
    bad = [r for r in rooms if r not in ROOMS]
    if bad:
        p.error(f"--rooms {bad} not allowed; use some of {list(ROOMS)}")
    config = Table1Config(rooms=rooms, seeds=tuple(int(s) for s in a.seeds.split(",")),
                          episodes=a.episodes, train=config_from_args(TrainTaskConfig, a),
                          out_dir=a.out_dir, options_version=a.options_version)
    print(run_table1(config))
    if a.ship:
        print("shipped", [str(p) for p in ship_policies(config)])


if __name__ == "__main__":
    main()
