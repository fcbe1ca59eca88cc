"""Trains one skill (Navigate, Pick or Place): DAgger warm start from the expert, then PPO."""

from __future__ import annotations

import argparse
import json

from skills.train import TrainSkillConfig, train_skill
from when2ask_manip.config_args import add_config_args, config_from_args


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    add_config_args(parser, TrainSkillConfig)
    print(json.dumps(train_skill(config_from_args(TrainSkillConfig, parser.parse_args())),
                     indent=1))


if __name__ == "__main__":
    main()
