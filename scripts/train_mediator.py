"""Trains the When2Ask asking policy with PPO on the mediator MDP (training specs)."""

from __future__ import annotations

import argparse
import json
from dataclasses import fields

from mediator.train import TrainMediatorConfig, train_mediator


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    for f in fields(TrainMediatorConfig):
        flag = "--" + f.name.replace("_", "-")
        if f.type in ("bool", bool):
            parser.add_argument(flag, action="store_true")
        else:
            kind = {"int": int, "float": float, "str": str}[str(f.type)]
            parser.add_argument(flag, type=kind, default=f.default)
    args = parser.parse_args()
    config = TrainMediatorConfig(**{f.name: getattr(args, f.name) for f in fields(
        TrainMediatorConfig)})
    print(json.dumps(train_mediator(config), indent=1))


if __name__ == "__main__":
    main()
