"""Trains the When2Ask asking policy with PPO on the mediator MDP (training specs).
The same as `when2ask-manip train-mediator`."""

from __future__ import annotations

import sys

from when2ask_manip.cli import main

if __name__ == "__main__":
    sys.exit(main(["train-mediator", *sys.argv[1:]]))
