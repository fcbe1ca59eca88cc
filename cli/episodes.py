"""The commands that run episodes or read their results: demo, render-scene, eval-skill, table,
and the evaluate command's flags (its code: cli/evaluate.py)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from when2ask_manip.cli.args import (
    add_engine_args,
    add_skill_rules_arg,
    engine_config,
    nonneg_int,
    out_file,
    positive_int,
    skill_gates,
)
from when2ask_manip.cli.evaluate import evaluate_command
from when2ask_manip.cli.planner import add_planner_args
from when2ask_manip.mediator.methods import METHODS
from when2ask_manip.mediator.tasks.pickplace.shipped import EXPERIMENT_SKILL_RULE
from when2ask_manip.minigrid.names import TASK_NAMES
from when2ask_manip.skills.names import (
    ACTORS,
    SKILLS,
    regime_label,
    skill_rule_definitions,
)


def _demo(args: argparse.Namespace) -> int:
    from when2ask_manip.mediator.tasks.pickplace.demo import DemoConfig, run_demo

    methods = tuple(m.strip() for m in args.methods.split(",") if m.strip())
    print(f"skill regime: {regime_label(args.actor, args.skill_rules)} "
          f"(--skill-rules; the mediator experiment's default, chosen by its headroom: "
          f"{EXPERIMENT_SKILL_RULE}, docs/headroom.md)")
    summary = run_demo(DemoConfig(episodes=args.episodes, seed=args.seed, out_dir=args.out_dir,
                                  methods=methods, actor=args.actor, video=not args.no_video,
                                  skill_rules=args.skill_rules, engine=engine_config(args)))
    print(summary["table"])
    print(f"planner warm-up (its first query, not in LLM s/episode): "
          f"{summary['planner_warmup_s']:.1f} s")
    print(f"results: {args.out_dir / 'results.json'} (and one JSON per method); plot: "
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
                                    definitions=definitions)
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


def register(sub: argparse._SubParsersAction) -> None:
    demo = sub.add_parser("demo", help="the paper's comparison on held-out episodes: table, "
                          "curves, hand-off video")
    demo.add_argument("--episodes", type=positive_int, default=10,
                      help="test episodes per method (10; the paper's protocol: 250)")
    demo.add_argument("--seed", type=nonneg_int, default=0,
                      help="reset seed of the first episode")
    demo.add_argument("--out-dir", type=Path, default=Path("results/demo"))
    demo.add_argument("--methods", default=",".join(METHODS),
                      help="comma-separated subset of the methods (hardcoded, always, random, "
                           "onchange, never, when2ask)")
    demo.add_argument("--actor", default="learned", choices=ACTORS,
                      help="skills: the shipped learned checkpoints (default; they fail inside "
                      "options and at some hand-offs) or the scripted experts (they hand over "
                      "perfectly: a check of the machinery)")
    demo.add_argument("--no-video", action="store_true", help="skip the hand-off video")
    add_skill_rules_arg(demo, default=EXPERIMENT_SKILL_RULE)
    add_engine_args(demo)
    demo.set_defaults(func=_demo)

    scene = sub.add_parser("render-scene", help="save an RGB picture of an episode's scene")
    scene.add_argument("--split", default="test", choices=["train", "test"])
    scene.add_argument("--spec-index", type=nonneg_int, default=0)
    scene.add_argument("--seed", type=nonneg_int, default=0)
    scene.add_argument("--camera", default="third_person",
                       choices=["third_person", "overhead", "head_depth"])
    scene.add_argument("--width", type=positive_int, default=960)
    scene.add_argument("--height", type=positive_int, default=720)
    scene.add_argument("--out", type=out_file(".png", ".jpg", ".jpeg"),
                       default=Path("results/scene.png"))
    scene.set_defaults(func=_render_scene)

    ev = sub.add_parser("evaluate", help="run an asking policy on seeded held-out episodes")
    who = ev.add_mutually_exclusive_group(required=True)
    who.add_argument("--method", choices=[*METHODS, "oracle"],
                     help="a built-in method, or oracle: the privileged-lookahead headroom "
                          "(switch early where a rollout says it pays; --actor learned)")
    who.add_argument("--policy", default=None,
                     help="your own asking policy: package.module:factory (factory() returns "
                          "an AskingPolicy) or a stable-baselines3 PPO .zip (docs/policies.md)")
    ev.add_argument("--task", default="pickplace", choices=["pickplace", *TASK_NAMES],
                    help="pickplace (the MuJoCo benchmark) or one of the paper's five MiniGrid "
                         "rooms (Table 1)")
    ev.add_argument("--episodes", type=positive_int, default=20)
    ev.add_argument("--split", default="test", choices=["train", "test"])
    ev.add_argument("--seed", type=nonneg_int, default=0)
    ev.add_argument("--penalty", type=float, default=0.1, help="lambda of eq. 1")
    ev.add_argument("--json", type=out_file(".json"), default=None,
                    help="write episodes and summary here")
    ev.add_argument("--checkpoint", type=Path, default=None,
                    help="when2ask / never: policy checkpoint (default: the shipped one)")
    ev.add_argument("--deterministic", action=argparse.BooleanOptionalAction, default=True,
                    help="when2ask, never, --policy .zip: the most likely action, as the "
                         "authors evaluate their mediator (default); --no-deterministic "
                         "(or --sampled): a seeded sample, as in training")
    ev.add_argument("--sampled", dest="deterministic", action="store_false",
                    help="the same as --no-deterministic")
    ev.add_argument("--actor", default="scripted", choices=ACTORS,
                    help="skills: scripted experts or the shipped learned checkpoints")
    add_skill_rules_arg(ev, default=EXPERIMENT_SKILL_RULE)
    ev.add_argument("--ask-on-termination", action=argparse.BooleanOptionalAction,
                    default=None, help="ask whenever the running option's termination test "
                    "passes, whatever the policy says (default: on for when2ask, random and "
                    "--policy, as the authors' code; the other methods ask there by their "
                    "own rule)")
    ev.add_argument("--translator-noise", type=float, default=0.0,
                    help="p in [0, 1]: each fact, at each step, dropped or replaced by its "
                    "negation with probability p (the paper's imperfect translator; "
                    "MediatorConfig.translator_noise)")
    ev.add_argument("--translator-phrasing", default="vocabulary",
                    help="how the translator words its facts: vocabulary (its own), or the "
                    "free-form set free, free_fresh or free_caption (paraphrases, negations, "
                    "off-task facts; read them with --read-facts free; "
                    "MediatorConfig.translator_phrasing)")
    add_engine_args(ev)
    add_planner_args(ev)
    ev.set_defaults(func=evaluate_command)

    es = sub.add_parser("eval-skill", help="success rate of one skill on seeded test episodes")
    es.add_argument("--skill", required=True, choices=SKILLS)
    es.add_argument("--checkpoint", type=Path, default=None,
                    help="skill checkpoint (default: the shipped one)")
    es.add_argument("--scripted", action="store_true", help="evaluate the scripted expert")
    es.add_argument("--random", action="store_true", help="evaluate uniform random actions")
    es.add_argument("--episodes", type=positive_int, default=50)
    es.add_argument("--seed", type=nonneg_int, default=0,
                    help="reset seed of the first episode")
    es.add_argument("--split", default="test", choices=["train", "test"])
    es.add_argument("--json", action="store_true", help="one JSON object as the last line")
    es.add_argument("--out", type=out_file(".json"), default=None,
                    help="write the report with episodes")
    es.add_argument("--depth-size", type=int, default=None,
                    help="rendered depth side (default: the checkpoint's training size, 128)")
    add_engine_args(es)
    es.add_argument("--nav-handoff-prob", type=float, default=0.0,
                    help="navigate: share of episodes that start where the chain hands over "
                         "(after the scripted Pick or Place)")
    add_skill_rules_arg(es, gate_flags=True)
    es.set_defaults(func=_eval_skill)

    table = sub.add_parser("table", help="combine evaluate JSON files into the paper's Table 2")
    table.add_argument("results", nargs="+", help="JSON files written by evaluate --json")
    table.add_argument("--csv", type=out_file(".csv"), default=None)
    table.set_defaults(func=_table)
