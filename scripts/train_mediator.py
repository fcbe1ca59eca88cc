"""Trains the When2Ask asking policy with PPO on the mediator MDP (training specs)."""

from __future__ import annotations

import argparse
import json

from mediator.train import TrainMediatorConfig, train_mediator
from when2ask_manip.config_args import add_config_args, config_from_args


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    add_config_args(parser, TrainMediatorConfig)
    print(json.dumps(train_mediator(config_from_args(TrainMediatorConfig, parser.parse_args())),
                     indent=1))


if __name__ == "__main__":
    main()
