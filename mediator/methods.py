"""The methods the benchmark compares, in one registry: their asking policies, the shipped
checkpoints and the files a training run writes, plus a user's own policy (`module:factory` or
an SB3 `.zip`)."""

from __future__ import annotations

import importlib
import os
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from when2ask_manip.mediator.baselines import RULES

if TYPE_CHECKING:  # the learned policies import torch and SB3: only when one is made
    from when2ask_manip.mediator.baselines import AskingPolicy

# Table 2's rows: the paper's methods and OnChange (ask at termination and when the facts change)
BASELINES = tuple(RULES)  # rules, no training, no checkpoint (mediator/baselines.py: RULES)
METHODS = (*BASELINES, "never", "when2ask")
# The headroom rows: best-of (an episode solved by any baseline, from their reports) and
# oracle (privileged lookahead, mediator/tasks/pickplace/oracle.py); evaluate runs the oracle.
HEADROOM = ("best-of", "oracle")
# Methods that ask whenever the running option's termination test passes unless told
# otherwise (MediatorConfig.ask_on_termination; the authors' code); a user's --policy too.
# Hard-coded, Always and OnChange ask there by their own rule; Never does not ask.
ASK_ON_TERMINATION = ("random", "when2ask")
LEARNED = ("when2ask", "never")  # the methods with a trained checkpoint
RUN_FILES = {"when2ask": "asking_policy.pt", "never": "never_policy.pt"}  # in a run's out dir


def check_method(method: str) -> None:
    if method not in METHODS:
        raise ValueError(f"method={method!r} is not allowed; use one of {METHODS}")


def make_policy(method: str, seed: int = 0, checkpoint: str | Path | None = None,
                deterministic: bool = True) -> AskingPolicy:
    """The asking policy of a built-in method; the learned ones load `checkpoint` (a task's
    shipped file: Pick&Place's tasks/pickplace/shipped.py, MiniGrid's shipped_grid_policy) and
    take their most likely action, as the authors evaluate their mediator
    (deterministic=False: a seeded sample)."""
    from when2ask_manip.mediator.checkpoint import NeverMediator, WhenToAskMediator

    check_method(method)
    if method in RULES:
        return RULES[method](seed)
    if checkpoint is None:
        raise ValueError(f"method={method!r} needs a checkpoint (a trained policy's .pt); a "
                         "task's shipped one: tasks/pickplace/shipped.py: shipped_policy, "
                         "tasks/minigrid/task.py: shipped_grid_policy")
    path = Path(checkpoint)
    if not path.is_file():
        raise ValueError(f"checkpoint {str(path)!r} does not exist; train one with "
                         f"when2ask-manip train-mediator --method {method}")
    cls = NeverMediator if method == "never" else WhenToAskMediator
    return cls(path, deterministic)


def user_policy(spec: str, deterministic: bool = True) -> AskingPolicy:
    """A user's asking policy: `package.module:factory` (factory() returns an AskingPolicy) or
    the path of a stable-baselines3 `.zip` trained on the mediator env (ask/keep actions)."""
    from when2ask_manip.mediator.baselines import AskingPolicy
    from when2ask_manip.mediator.checkpoint import SB3Mediator

    if spec.endswith(".zip"):
        if not Path(spec).is_file():
            raise ValueError(f"--policy {spec!r}: no such file")
        return SB3Mediator(Path(spec), deterministic)
    module_name, sep, attr = spec.partition(":")
    if not sep or not module_name or not attr:
        raise ValueError(f"--policy {spec!r} is not allowed; give package.module:factory or a "
                         "stable-baselines3 .zip")
    if os.getcwd() not in sys.path:  # a module in the current folder, as uvicorn finds apps
        sys.path.insert(0, os.getcwd())
    try:
        module = importlib.import_module(module_name)
    except ImportError as err:
        raise ValueError(f"--policy {spec!r}: cannot import {module_name!r} ({err})") from err
    factory = getattr(module, attr, None)
    if not callable(factory):
        raise ValueError(f"--policy {spec!r}: {module_name} has no callable {attr!r}")
    policy = factory()
    if not isinstance(policy, AskingPolicy):
        raise ValueError(f"--policy {spec!r}: {attr}() returned {type(policy).__name__}, not an "
                         "AskingPolicy (when2ask_manip.mediator.baselines)")
    return policy
