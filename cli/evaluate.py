"""The evaluate command: one path for every task (Pick&Place and the MiniGrid rooms, both on the
rollout engine), the oracle's lookahead beside it."""

from __future__ import annotations

import argparse
from dataclasses import dataclass, replace
from pathlib import Path

from when2ask_manip.cli.args import add_engine_args, add_skill_rules_arg, engine_config, out_file
from when2ask_manip.cli.planner import add_planner_args, planner_config
from when2ask_manip.config_args import add_config_args, check_fields, config_from_args, setting
from when2ask_manip.mediator.methods import METHODS
from when2ask_manip.mediator.tasks.pickplace.shipped import EXPERIMENT_SKILL_RULE
from when2ask_manip.mediator.tasks.pickplace.translator import TRANSLATOR_PHRASINGS
from when2ask_manip.minigrid.names import TASK_NAMES
from when2ask_manip.skills.names import (
    ACTORS,
    regime_label,
    skill_rule_definitions,
    skill_rule_gates,
)


@dataclass(frozen=True)
class EvaluateConfig:
    """The evaluate command's own settings: its flags are generated from these fields (the
    skills' regime from cli.args.SkillRulesFlags, the engine's from EngineConfig, the
    planner's from PlannerConfig)."""

    # a built-in method, or oracle: the privileged-lookahead headroom (switch early where a
    # rollout says it pays; --actor learned)
    method: str | None = setting(None, choices=(*METHODS, "oracle"))
    # your own asking policy instead: package.module:factory (factory() returns an
    # AskingPolicy) or a stable-baselines3 PPO .zip (docs/policies.md)
    policy: str | None = None
    # pickplace (the MuJoCo benchmark) or one of the paper's five MiniGrid rooms (Table 1)
    task: str = setting("pickplace", choices=("pickplace", *TASK_NAMES))
    episodes: int = setting(20, low=1)  # test episodes (episode k: reset seed seed + k)
    split: str = setting("test", choices=("train", "test"))  # Pick&Place's episode specs
    seed: int = setting(0, low=0)  # reset seed of the first episode (its policy seeded so)
    penalty: float = setting(0.1, low=0)  # lambda of eq. 1
    json: Path | None = None  # write episodes and summary here (.json)
    checkpoint: Path | None = None  # when2ask / never: policy checkpoint (none: the shipped one)
    # when2ask, never, --policy .zip: the most likely action, as the authors evaluate their
    # mediator (default); --no-deterministic (or --sampled): a seeded sample, as in training
    deterministic: bool = True
    # skills: scripted experts or the shipped learned checkpoints
    actor: str = setting("scripted", choices=ACTORS)
    # ask whenever the running option's termination test passes, whatever the policy says
    # (default: on for when2ask, random and --policy, as the authors' code; the other methods
    # ask there by their own rule)
    ask_on_termination: bool | None = None
    # p: each fact, at each step, dropped or replaced by its negation with probability p (the
    # paper's imperfect translator; MediatorConfig.translator_noise)
    translator_noise: float = setting(0.0, low=0, high=1)
    # how the translator words its facts: vocabulary (its own), or a free-form set of
    # paraphrases, negations and off-task facts (read them with --read-facts free;
    # MediatorConfig.translator_phrasing)
    translator_phrasing: str = setting("vocabulary", choices=TRANSLATOR_PHRASINGS)
    # Pick&Place: reset seeds whose records keep every env action and ask (record["replay"]),
    # for a video of exactly this run (scripts/render_handoff.py --left-report/--right-report)
    replay_seeds: tuple[int, ...] = ()

    def __post_init__(self) -> None:
        check_fields(self)
        if (self.method is None) == (self.policy is None):
            raise ValueError("give one of --method (a built-in method) and --policy (your own)")
        if self.replay_seeds and (self.task != "pickplace" or self.method == "oracle"):
            raise ValueError(f"--replay-seeds {','.join(map(str, self.replay_seeds))}: only "
                             "Pick&Place's evaluations keep replays (task pickplace, not the "
                             f"oracle); got task {self.task!r}, method {self.method!r}")


def add_evaluate_args(p: argparse.ArgumentParser) -> None:
    """evaluate's flags: EvaluateConfig's (checked as they parse), the skills' regime, the
    engine's, the planner's."""
    add_config_args(p, EvaluateConfig, types={"json": out_file(".json"), "checkpoint": Path},
                    aliases={"--sampled": ("deterministic", False)}, check_bounds=True)
    add_skill_rules_arg(p, default=EXPERIMENT_SKILL_RULE)
    add_engine_args(p)
    add_planner_args(p)


def evaluate_command(args: argparse.Namespace) -> int:
    """evaluate: one path for every task; the task's own part builds the policy, the env and
    what its report adds (_pickplace_run, _minigrid_run)."""
    from when2ask_manip.atomic import JsonLines, episodes_log_path
    from when2ask_manip.mediator.evaluate import evaluate

    config_from_args(EvaluateConfig, args)  # every setting checked before anything loads
    if args.task == "pickplace" and args.method == "oracle":
        return _evaluate_oracle(args)
    run = _pickplace_run if args.task == "pickplace" else _minigrid_run
    policy, env, describe = run(args)
    log = JsonLines(episodes_log_path(args.json)) if args.json else None
    try:
        report = evaluate(env, policy, args.episodes, args.seed, on_episode=log)
    finally:
        env.close()
        if log is not None:
            log.close()
    if getattr(policy, "meta", None):  # a trained policy: which of its two readings ran
        report["method"] += " (argmax)" if args.deterministic else " (sampled)"
    if args.policy is not None:
        report["policy"] = args.policy
    report["ask_on_termination"] = env.config.ask_on_termination
    report.update(describe())
    return _report_out(args, report, log, f"steps {report['summary']['steps']['mean']:.1f}")


def _method_policy(args: argparse.Namespace):
    """The asking policy of --policy (a user's) or --method (the registry's)."""
    from when2ask_manip.mediator.methods import make_policy, user_policy

    if args.policy is not None:
        return user_policy(args.policy, args.deterministic)
    return make_policy(args.method, args.seed, args.checkpoint, args.deterministic)


def _pickplace_run(args: argparse.Namespace) -> tuple:
    """Pick&Place's part of evaluate: (policy, the rollout engine's env, report fields)."""
    from when2ask_manip.mediator.checkpoint import mediator_sizes
    from when2ask_manip.mediator.methods import LEARNED
    from when2ask_manip.mediator.tasks.pickplace.env import MediatorConfig
    from when2ask_manip.mediator.tasks.pickplace.shipped import shipped_policy
    from when2ask_manip.mediator.tasks.pickplace.vec_env import VecMediatorEnv
    from when2ask_manip.planner import Planner

    engine = _engine(args)  # a bad --num-envs fails here, before anything loads
    MediatorConfig(translator_noise=args.translator_noise,  # and a bad noise or phrasing
                   translator_phrasing=args.translator_phrasing)
    _check_phrasing(args, planner_config(args))
    nav_gate, pick_gate = skill_rule_gates(args.skill_rules)
    if args.method in LEARNED and args.checkpoint is None:  # the one shipped for the skills
        args.checkpoint = shipped_policy(args.method, args.actor, args.skill_rules)
    policy = _method_policy(args)
    never = args.method == "never"
    planner = None if never else Planner(planner_config(args))
    meta = getattr(policy, "meta", None)
    sizes = mediator_sizes(meta) if meta else {}  # what a trained policy was trained on
    env = VecMediatorEnv(None if never else planner.plan,
                         MediatorConfig(split=args.split, penalty=args.penalty,
                                        mode="options" if never else "ask",
                                        ask_on_termination=ask_on_termination_for(args),
                                        translator_noise=args.translator_noise,
                                        translator_phrasing=args.translator_phrasing,
                                        replay_seeds=tuple(args.replay_seeds),
                                        skill_definitions=skill_rule_definitions(
                                            args.skill_rules), **sizes),
                         actor=args.actor, engine=engine,
                         plan_many=None if never else planner.plan_many,
                         nav_stop_gate=nav_gate, pick_grip_gate=pick_gate)

    def describe() -> dict:
        return {"actor": args.actor, "skill_rules": regime_label(args.actor, args.skill_rules),
                "translator_noise": args.translator_noise,
                "translator_phrasing": args.translator_phrasing,
                "depth_size": env.config.depth_size,
                "planner": None if never else _planner_record(planner)}
    return policy, env, describe


def _engine(args: argparse.Namespace):
    """The engine flags' config, with no more envs than episodes (no idle env)."""
    engine = engine_config(args)
    return replace(engine, num_envs=min(engine.num_envs, args.episodes))


def _check_phrasing(args: argparse.Namespace, planner_cfg) -> None:
    if args.translator_phrasing != "vocabulary" and planner_cfg.read_facts == "vocabulary":
        raise ValueError(f"--translator-phrasing {args.translator_phrasing} writes free-form "
                         "facts, which --read-facts vocabulary refuses: add --read-facts free")


def _planner_record(planner) -> dict:
    return {"model": planner.model_name, "interactions": planner.interactions,
            "cache_hits": planner.cache_hits}


def _report_out(args: argparse.Namespace, report: dict, log, tail: str) -> int:
    """Prints an evaluate report's success (Pick&Place: its three stages; a MiniGrid room:
    the task's) and interactions, then `tail`, and writes it to --json atomically (beside its
    per-episode log, where it has one)."""
    from when2ask_manip.atomic import write_json_atomic

    s = report["summary"]
    if "task" in report:
        rates = f"{report['task']} {report['method']}: success {s['success']['mean']:.1%}"
    else:
        rates = (f"{report['method']}: Stage1 {s['stage1_success']['mean']:.1%}  Stage2 "
                 f"{s['stage2_success']['mean']:.1%}  Stage3 {s['stage3_success']['mean']:.1%}")
    print(f"{rates}  interactions {s['interactions']['mean']:.2f}  {tail}")
    if args.json:
        write_json_atomic(args.json, report)
        print(f"wrote {args.json}" + (f" (episodes as they finished: {log.path})" if log else ""))
    return 0


def ask_on_termination_for(args: argparse.Namespace) -> bool:
    """--ask-on-termination / --no-ask-on-termination, else the method's default (on for
    When2Ask, Random and a user's --policy, as the authors' code; the others ask there by
    their own rule, or never ask)."""
    from when2ask_manip.mediator.methods import ASK_ON_TERMINATION

    if args.ask_on_termination is not None:
        return bool(args.ask_on_termination)
    return args.policy is not None or args.method in ASK_ON_TERMINATION


def _evaluate_oracle(args: argparse.Namespace) -> int:
    """evaluate --method oracle: the privileged-lookahead headroom row
    (mediator/tasks/pickplace/oracle.py)."""
    from when2ask_manip.atomic import JsonLines, episodes_log_path
    from when2ask_manip.engine import episode_schedule
    from when2ask_manip.mediator.evaluate import summarize_episodes
    from when2ask_manip.mediator.tasks.pickplace.env import MediatorConfig
    from when2ask_manip.mediator.tasks.pickplace.oracle import CHECK_EVERY, evaluate_oracle
    from when2ask_manip.mediator.tasks.pickplace.vec_env import VecMediatorEnv
    from when2ask_manip.planner import Planner

    engine = _engine(args)
    schedule = episode_schedule(args.episodes, args.seed, args.split)
    if args.translator_noise or args.translator_phrasing != "vocabulary":
        raise ValueError("--translator-noise / --translator-phrasing: the oracle's "
                         "lookahead runs the expert translator; drop the flags")
    if args.actor != "learned":
        raise ValueError("--method oracle needs --actor learned: the scripted experts hand "
                         "over perfectly, so there is nothing to look ahead for")
    nav_gate, pick_gate = skill_rule_gates(args.skill_rules)
    planner = Planner(planner_config(args))
    env = VecMediatorEnv(planner.plan, MediatorConfig(
        split=args.split, penalty=args.penalty,
        skill_definitions=skill_rule_definitions(args.skill_rules)),
                         actor="learned", engine=engine, plan_many=planner.plan_many,
                         nav_stop_gate=nav_gate, pick_grip_gate=pick_gate)
    log = JsonLines(episodes_log_path(args.json)) if args.json else None
    from tqdm import tqdm

    bar = tqdm(total=len(schedule), desc="evaluate oracle", unit="ep")
    try:
        records, wall = evaluate_oracle(env, planner.plan_many, schedule, progress=lambda r: (
            bar.update(), log is not None and log(r)))
    finally:
        bar.close()
        env.close()
        if log is not None:
            log.close()
    for r in records:
        r.pop("index", None)
    report = {"method": "oracle", "split": args.split, "seed": args.seed,
              "engine": env.engine.to_dict(), "episodes": records,
              "summary": summarize_episodes(records), "actor": "learned",
              "skill_rules": args.skill_rules, "ask_on_termination": False,
              "depth_size": env.config.depth_size,
              "oracle": {"check_every": CHECK_EVERY, "wall_s": wall,
                         "rollouts": sum(r["oracle_rollouts"] for r in records),
                         "rollout_steps": sum(r["oracle_rollout_steps"] for r in records)},
              "planner": _planner_record(planner)}
    oracle = report["oracle"]
    return _report_out(args, report, log, f"({oracle['rollouts']} rollouts, "
                                           f"{oracle['rollout_steps']} steps, {wall:.0f} s)")


def _minigrid_run(args: argparse.Namespace) -> tuple:
    """A MiniGrid room's part of evaluate (--task minigrid-...): the same methods and JSON
    schema; (policy, the room's mediator MDP, report fields)."""
    from when2ask_manip.mediator.checkpoint import (
        decision_settings,
        reads_facts,
        reads_option_status,
    )
    from when2ask_manip.mediator.protocol import TaskMediatorConfig
    from when2ask_manip.mediator.task_env import TaskVecEnv
    from when2ask_manip.mediator.tasks.minigrid.table import METHOD_ORDER as GRID_METHODS
    from when2ask_manip.mediator.tasks.minigrid.task import (
        MiniGridTask,
        grid_planner,
        shipped_grid_policy,
    )

    task = MiniGridTask.from_name(args.task)
    engine = _engine(args)  # a bad --num-envs fails here, before anything loads
    if args.method in ("never", "oracle"):
        raise ValueError(f"--method {args.method} is Pick&Place only; MiniGrid's methods are "
                         f"{', '.join(GRID_METHODS)} (the paper's Table 1 and the rule "
                         "baselines)")
    if args.split != "test":
        raise ValueError(f"--split {args.split!r}: MiniGrid tasks evaluate on their 100 test "
                         "seeds only")
    if args.method == "when2ask" and args.checkpoint is None:
        args.checkpoint = shipped_grid_policy(task.room, task.options_version)
    policy = _method_policy(args)
    planner_cfg = planner_config(args)
    if planner_cfg.backend != "transformers" or planner_cfg.model is not None:
        raise ValueError("MiniGrid tasks run the bundled local model (with --no-tuned: without "
                         f"its MiniGrid adapter); --backend {planner_cfg.backend!r} / --model "
                         f"{planner_cfg.model!r} are Pick&Place only")
    planner = grid_planner(task, tuned=planner_cfg.tuned, threads=engine.torch_threads)
    meta = getattr(policy, "meta", None)  # a trained policy reads the status if it was trained so
    env = TaskVecEnv(task, planner, TaskMediatorConfig(
        penalty=args.penalty, option_status=bool(meta) and reads_option_status(meta),
        fact_input=bool(meta) and reads_facts(meta),
        ask_on_termination=ask_on_termination_for(args),
        **(decision_settings(meta) if meta else {})), engine=engine)
    return policy, env, lambda: {"planner": planner.describe()}
