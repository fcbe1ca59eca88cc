"""What the MiniGrid options allow, with the expert rule in place of the LLM (the tuned planner
answers as the rule on every test observation, docs/minigrid.md): the rule baselines in every
room with each options version (asks at termination as evaluate's defaults), and how their
lost episodes ended (the last option run).

    python scripts/grid_options_ceiling.py --json docs/records/minigrid_v2/ceiling_rule.json
"""

from __future__ import annotations

import argparse
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

from when2ask_manip.atomic import write_json_atomic
from when2ask_manip.config_args import add_config_args, setting
from when2ask_manip.engine import EngineConfig
from when2ask_manip.mediator.baselines import RULES
from when2ask_manip.mediator.evaluate import evaluate
from when2ask_manip.mediator.methods import ASK_ON_TERMINATION
from when2ask_manip.mediator.protocol import TaskMediatorConfig
from when2ask_manip.mediator.task_env import TaskVecEnv
from when2ask_manip.mediator.tasks.minigrid.task import MiniGridTask
from when2ask_manip.mediator.tasks.minigrid.translator import expert_plan
from when2ask_manip.minigrid.names import OPTIONS_VERSIONS, ROOMS


@dataclass
class RuleAnswer:
    option: str

    def to_dict(self) -> dict:
        return {"option": self.option}


def rule_planner(facts: list[str], current: str | None, options: list[str]) -> RuleAnswer:
    return RuleAnswer(expert_plan(facts))


@dataclass(frozen=True)
class GridOptionsCeilingArgs:
    """The script's settings (its flags)."""

    episodes: int = setting(100, low=1)  # test episodes per room, options version and method
    json: Path | None = None  # also write the rows' JSON here


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    add_config_args(p, GridOptionsCeilingArgs, check_bounds=True, types={"json": Path})
    a = p.parse_args()
    rows = []
    for room in ROOMS:
        for version in OPTIONS_VERSIONS:
            for method in ("hardcoded", "onchange", "always", "random"):
                env = TaskVecEnv(MiniGridTask(room, options_version=version), rule_planner,
                                 TaskMediatorConfig(
                                     ask_on_termination=method in ASK_ON_TERMINATION),
                                 engine=EngineConfig(workers=0, torch_threads=1))
                try:
                    report = evaluate(env, RULES[method](0), a.episodes, progress=False)
                finally:
                    env.close()
                lost = Counter(e["options"][-1]["option"].split(" ")[0] if e["options"]
                               else "none" for e in report["episodes"] if not e["success"])
                s = report["summary"]
                rows.append({"room": room, "options_version": version, "method": method,
                             "success": s["success"]["mean"],
                             "interactions": s["interactions"]["mean"],
                             "lost_in": dict(lost)})
                print(f"{room} v{version} {method}: {s['success']['mean']:.0%} "
                      f"{s['interactions']['mean']:.2f} asks, lost in {dict(lost)}")
    if a.json:
        write_json_atomic(a.json, {"planner": "the expert rule (grid_translator.expert_plan)",
                                   "episodes": a.episodes, "rows": rows})


if __name__ == "__main__":
    main()
