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


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__)
    add_config_args(p, Table1Config, exclude=("train",), check_bounds=True)
    p.add_argument("--ship", action="store_true",
                   help="then ship each room's seed-0 policy to assets/checkpoints/minigrid/")
    add_config_args(p.add_argument_group("training (per room and seed)"), TrainTaskConfig,
                    exclude=("task", "seed", "out_dir", "resume"))
    a = p.parse_args()
    config = config_from_args(Table1Config, a, train=config_from_args(TrainTaskConfig, a))
    print(run_table1(config))
    if a.ship:
        print("shipped", [str(p) for p in ship_policies(config)])


if __name__ == "__main__":
    main()
