"""Trains one skill (Navigate, Pick or Place): DAgger warm start from the expert, then PPO.
The same as `when2ask-manip train-skill`."""

from __future__ import annotations

import sys

from when2ask_manip.cli import main

if __name__ == "__main__":
    sys.exit(main(["train-skill", *sys.argv[1:]]))
