"""The commands that run episodes or read their results: demo, render-scene, eval-skill, table,
and the evaluate command's flags (its code: cli/evaluate.py)."""

from __future__ import annotations

import argparse
import json
from dataclasses import dataclass
from pathlib import Path

from when2ask_manip.cli.args import (
    add_engine_args,
    add_skill_rules_arg,
    engine_config,
    out_file,
    skill_gates,
)
from when2ask_manip.cli.evaluate import add_evaluate_args, evaluate_command
from when2ask_manip.config_args import add_config_args, config_from_args, setting
from when2ask_manip.mediator.tasks.pickplace.shipped import EXPERIMENT_SKILL_RULE
from when2ask_manip.skills.names import (
    SKILLS,
    regime_label,
    skill_rule_definitions,
)


@dataclass(frozen=True)
class RenderSceneConfig:
    """render-scene's settings (its flags are generated from these)."""

    split: str = setting("test", choices=("train", "test"))  # the episode specs' split
    spec_index: int = setting(0, low=0)  # the scene's spec in that split
    seed: int = setting(0, low=0)  # the reset seed
    camera: str = setting("third_person", choices=("third_person", "overhead", "head_depth"))
    width: int = setting(960, low=1)  # picture width in pixels
    height: int = setting(720, low=1)  # picture height in pixels
    out: Path = Path("results/scene.png")  # the picture (.png, .jpg or .jpeg)


@dataclass(frozen=True)
class EvalSkillConfig:
    """eval-skill's own settings (its flags are generated from these; the skills' regime and
    the engine's from their configs)."""

    skill: str | None = setting(None, choices=SKILLS)  # the skill to evaluate (required)
    checkpoint: Path | None = None  # skill checkpoint (none: the shipped one)
    scripted: bool = False  # evaluate the scripted expert
    random: bool = False  # evaluate uniform random actions
    episodes: int = setting(50, low=1)  # test episodes (episode k: reset seed seed + k)
    seed: int = setting(0, low=0)  # reset seed of the first episode
    split: str = setting("test", choices=("train", "test"))  # the episode specs' split
    json: bool = False  # one JSON object as the last line
    out: Path | None = None  # write the report with episodes (.json)
    # rendered depth side (none: the checkpoint's training size, 128)
    depth_size: int | None = setting(None, low=1)
    # navigate: share of episodes that start where the chain hands over (after the scripted
    # Pick or Place)
    nav_handoff_prob: float = setting(0.0, low=0, high=1)


def _demo(args: argparse.Namespace) -> int:
    from when2ask_manip.mediator.tasks.pickplace.demo import DemoConfig, run_demo

    config = config_from_args(DemoConfig, args, engine=engine_config(args))
    print(f"skill regime: {regime_label(config.actor, config.skill_rules)} "
          f"(--skill-rules; the mediator experiment's default, chosen by its headroom: "
          f"{EXPERIMENT_SKILL_RULE}, docs/headroom.md)")
    summary = run_demo(config)
    print(summary["table"])
    print(f"planner warm-up (its first query, not in LLM s/episode): "
          f"{summary['planner_warmup_s']:.1f} s")
    print(f"results: {config.out_dir / 'results.json'} (and one JSON per method); plot: "
          f"{summary['results_plot']}")
    if summary["curves"]:
        print(f"training curves of the shipped asking policy: {summary['curves']}")
    if summary["video"]:
        v = summary["video"]
        kind = (f"Hard-coded fails ({v['hardcoded_end']}) where When2Ask gets further"
                if v["handoff_failure"] else
                "no episode where Hard-coded fails and When2Ask gets further; episode 0")
        print(f"video:   {summary['video']['path']} ({kind})")
    return 0


def _render_scene(args: argparse.Namespace) -> int:
    import imageio.v2 as imageio

    from when2ask_manip.env import PickPlaceEnv

    env = PickPlaceEnv(split=args.split, spec_index=args.spec_index, use_depth=False,
                       render_mode="rgb_array", render_width=args.width,
                       render_height=args.height)
    env.reset(seed=args.seed)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    imageio.imwrite(args.out, env.render_camera(args.camera))
    env.close()
    print(f"wrote {args.out}")
    return 0


def _eval_skill(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from when2ask_manip.atomic import JsonLines, episodes_log_path, write_json_atomic
    from when2ask_manip.skills.actor import shipped_skill_checkpoint
    from when2ask_manip.skills.evaluate import evaluate_skill

    config_from_args(EvalSkillConfig, args)  # every setting checked before anything loads
    if args.scripted and args.random:
        raise ValueError("--scripted and --random are exclusive: pick one actor")
    definitions = skill_rule_definitions(args.skill_rules)
    actor = ("scripted" if args.scripted else "random" if args.random
             else args.checkpoint or shipped_skill_checkpoint(args.skill, definitions))
    nav_gate, pick_gate = skill_gates(args)
    log = JsonLines(episodes_log_path(args.out)) if args.out else None
    # delay: a bad input fails before the bar would show, and its error stays one line.
    with tqdm(total=args.episodes, desc=f"eval-skill {args.skill}", unit="ep", delay=2) as bar:
        try:
            report = evaluate_skill(args.skill, actor, args.episodes, args.seed, args.split,
                                    depth_size=args.depth_size, threads=args.torch_threads,
                                    nav_handoff_prob=args.nav_handoff_prob,
                                    num_envs=args.num_envs, workers=args.workers,
                                    progress=lambda record: (
                                        bar.update(), log is not None and log(record)),
                                    nav_stop_gate=nav_gate, pick_grip_gate=pick_gate,
                                    definitions=definitions, skill_forward=args.skill_forward)
        finally:
            if log is not None:
                log.close()
    report["skill_rules"] = args.skill_rules
    lo, hi = report["ci95"]
    print(f"{args.skill} ({report['actor']}): success {report['success_rate']:.1%} "
          f"[{lo:.1%}, {hi:.1%}] over {report['n']} {args.split} episodes, "
          f"{report['mean_steps']:.0f} steps mean, {report['ms_per_step']:.1f} ms/step")
    if args.out:
        write_json_atomic(args.out, report)
        print(f"wrote {args.out} (episodes as they finished: {log.path})")
    if args.json:
        print(json.dumps({k: v for k, v in report.items() if k != "episodes"}))
    return 0


def _table(args: argparse.Namespace) -> int:
    from when2ask_manip.atomic import write_text_atomic
    from when2ask_manip.mediator.results_table import load_report, results_table

    reports = [load_report(Path(p)) for p in args.results]
    grid = [r for r in reports if str(r.get("task", "pickplace")).startswith("minigrid-")]
    if grid:
        from when2ask_manip.mediator.tasks.minigrid.table import grid_table

        if len(grid) != len(reports):
            raise ValueError("give MiniGrid reports (Table 1) or Pick&Place reports (Table 2), "
                             "not both at once")
        print(grid_table(grid))
        return 0
    markdown, csv_text = results_table(reports)
    print(markdown)
    if args.csv:
        args.csv.parent.mkdir(parents=True, exist_ok=True)
        write_text_atomic(args.csv, csv_text)
        print(f"wrote {args.csv}")
    return 0


def comma_list(text: str) -> tuple[str, ...]:
    """A comma-separated flag value as a tuple of its non-empty items."""
    return tuple(m.strip() for m in text.split(",") if m.strip())


def register(sub: argparse._SubParsersAction, command: str | None = None) -> None:
    """`command`: the one being run (None: build every command's flags)."""
    demo = sub.add_parser("demo", help="the paper's comparison on held-out episodes: table, "
                          "curves, hand-off video")
    if command in (None, "demo"):  # DemoConfig's module loads the engine: only when needed
        from when2ask_manip.mediator.tasks.pickplace.demo import DemoConfig

        add_config_args(demo, DemoConfig, exclude=("engine",), check_bounds=True,
                        types={"out_dir": Path, "methods": comma_list},
                        defaults={"methods": ",".join(DemoConfig().methods)})
        add_engine_args(demo)
    demo.set_defaults(func=_demo)

    scene = sub.add_parser("render-scene", help="save an RGB picture of an episode's scene")
    add_config_args(scene, RenderSceneConfig, check_bounds=True,
                    types={"out": out_file(".png", ".jpg", ".jpeg")})
    scene.set_defaults(func=_render_scene)

    ev = sub.add_parser("evaluate", help="run an asking policy on seeded held-out episodes")
    add_evaluate_args(ev)
    ev.set_defaults(func=evaluate_command)

    es = sub.add_parser("eval-skill", help="success rate of one skill on seeded test episodes")
    add_config_args(es, EvalSkillConfig, check_bounds=True, required=("skill",),
                    types={"checkpoint": Path, "out": out_file(".json")})
    add_engine_args(es)
    add_skill_rules_arg(es, gate_flags=True)
    es.set_defaults(func=_eval_skill)

    table = sub.add_parser("table", help="combine evaluate JSON files into the paper's Table 2")
    table.add_argument("results", nargs="+", help="JSON files written by evaluate --json")
    table.add_argument("--csv", type=out_file(".csv"), default=None)
    table.set_defaults(func=_table)
