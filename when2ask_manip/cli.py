"""The `when2ask-manip` command line."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


def _demo(args: argparse.Namespace) -> int:
    from mediator.demo import DemoConfig, run_demo

    methods = tuple(m.strip() for m in args.methods.split(",") if m.strip())
    summary = run_demo(DemoConfig(episodes=args.episodes, seed=args.seed, out_dir=args.out_dir,
                                  methods=methods, actor=args.actor, video=not args.no_video,
                                  num_envs=args.num_envs, workers=args.workers,
                                  torch_threads=args.torch_threads))
    print(summary["table"])
    print(f"results: {args.out_dir / 'results.json'} (and one JSON per method)")
    if summary["curves"]:
        print(f"curves:  {summary['curves']}")
    if summary["video"]:
        kind = "a hand-off failure" if summary["video"]["handoff_failure"] else \
            "no hand-off failure found; episode 0"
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


def _planner_config(args: argparse.Namespace):
    from when2ask_manip.planner import PlannerConfig

    return PlannerConfig(backend=args.backend, model=args.model, tuned=not args.untuned,
                         adapter=args.adapter, template=args.template, choice=args.choice,
                         max_retries=args.max_retries, strict=not args.lenient,
                         cache_path=args.cache, log_prompts=args.log_prompts,
                         base_url=args.base_url, api_key=args.api_key, timeout_s=args.timeout,
                         scoring=args.scoring, http_scoring=args.http_scoring,
                         dtype=args.dtype, threads=args.threads)


def _plan(args: argparse.Namespace) -> int:
    from when2ask_manip.options import Option
    from when2ask_manip.planner import Planner
    from when2ask_manip.planner.vocabulary import validate_facts

    try:
        facts = json.loads(args.facts)
    except json.JSONDecodeError as err:
        raise ValueError(f"--facts {args.facts!r} is not a JSON list of strings ({err})") from err
    current = Option.from_name(args.current) if args.current else None
    validate_facts(facts, strict=not args.lenient)  # before the model loads: fail fast
    planner = Planner(_planner_config(args))
    result = planner.plan(facts, current)
    if args.log_prompts:
        print(result.prompt)
    record = result.to_dict()
    record["prompt"] = result.prompt if args.log_prompts else None
    if args.json:
        print(json.dumps(record))
    else:
        print(result.option.value)
        print(f"raw={result.raw!r} latency={result.latency_s * 1000:.1f} ms "
              f"prompt_tokens={result.prompt_tokens} completion_tokens="
              f"{result.completion_tokens} cache_hit={result.cache_hit} "
              f"fallback={result.fallback}")
    return 0


def _planner_eval(args: argparse.Namespace) -> int:
    import tempfile
    from dataclasses import replace

    from when2ask_manip.planner import Planner
    from when2ask_manip.planner.evaluate import (
        eval_queries,
        evaluate_planner,
        format_report,
        load_training_facts,
    )
    from when2ask_manip.specs import write_json_atomic

    phrasings = tuple(args.phrasings.split(","))
    eval_queries(phrasings)  # a bad wording name fails here, before the model loads
    with tempfile.TemporaryDirectory() as tmp:
        # A fresh cache file: the first pass must be uncached, the second all hits.
        config = replace(_planner_config(args), cache_path=str(Path(tmp) / "cache.json"))
        planner = Planner(config)
        trained = load_training_facts(Path(planner.adapter)) if planner.adapter else None
        report = evaluate_planner(planner, trained, phrasings)
    print(format_report(report))
    if args.out:
        write_json_atomic(args.out, report)
        print(f"wrote {args.out}")
    if args.json:
        print(json.dumps(report))
    return 0


def _serve_llm(args: argparse.Namespace) -> int:
    import logging

    from when2ask_manip.planner.local_model import LocalModel
    from when2ask_manip.planner.planner import shipped_adapter
    from when2ask_manip.planner.server import LLMServer

    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(message)s")
    adapter = args.adapter
    if adapter is None and args.model is None and not args.untuned:
        adapter = shipped_adapter()
    # Bound before the model loads: a busy port is one line, at once.
    server = LLMServer(None, args.host, args.port, scoring=args.scoring)
    model = LocalModel(args.model, dtype=args.dtype, adapter=adapter, threads=args.threads)
    server.model = model
    print(f"serving {model.name} at http://{args.host}:{server.server_port}/v1", flush=True)
    try:
        server.serve_forever()
    except KeyboardInterrupt:
        pass
    finally:
        server.server_close()
    return 0


def _add_planner_args(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("planner")
    g.add_argument("--backend", default="transformers", choices=["transformers", "http"])
    g.add_argument("--model", default=None, help="local model folder or server model name")
    g.add_argument("--untuned", action="store_true", help="bundled model without the adapter")
    g.add_argument("--adapter", default=None, help="a LoRA adapter folder")
    g.add_argument("--template", default=None, help="prompt file under assets/prompts/")
    g.add_argument("--choice", default="score", choices=["score", "generate"])
    g.add_argument("--scoring", default="branch", choices=["branch", "sequence"],
                   help="transformers + score (and serve-llm's guided_choice): the options' "
                        "probability under constrained decoding, or their full likelihood")
    g.add_argument("--max-retries", type=int, default=2)
    g.add_argument("--lenient", action="store_true", help="pass unknown facts through")
    g.add_argument("--cache", default=None, help="JSON cache file shared by processes")
    g.add_argument("--log-prompts", action="store_true", help="print the exact prompt")
    g.add_argument("--base-url", default=None, help="http: server URL ($WHEN2ASK_LLM_URL)")
    g.add_argument("--api-key", default=None, help="http: token ($WHEN2ASK_LLM_API_KEY)")
    g.add_argument("--timeout", type=float, default=30.0, help="http: seconds per request")
    g.add_argument("--http-scoring", default="guided_choice", choices=["guided_choice", "logprobs"],
                   help="http + score: vLLM guided_choice, or /v1/completions log-probabilities")
    g.add_argument("--dtype", default="bfloat16", choices=["float32", "bfloat16", "float16"])
    g.add_argument("--threads", type=_positive_int, default=None)


def _engine(args: argparse.Namespace):
    from mediator.vec_env import EngineConfig

    return EngineConfig(num_envs=args.num_envs, workers=args.workers,
                        torch_threads=args.torch_threads)


def _add_engine_args(p: argparse.ArgumentParser, num_envs: int = 8) -> None:
    g = p.add_argument_group("rollout engine")
    g.add_argument("--num-envs", type=_positive_int, default=num_envs,
                   help=f"envs stepped together, the learned skills batched over them "
                        f"({num_envs})")
    g.add_argument("--workers", type=_nonneg_int, default=2,
                   help="worker processes holding the envs (2 for 2 cores; 0: in this process)")
    g.add_argument("--torch-threads", type=_positive_int, default=2,
                   help="torch threads of the main process (the batched forwards)")


def _evaluate(args: argparse.Namespace) -> int:
    from mediator.baselines import AlwaysMediator, HardCodedMediator, RandomMediator
    from mediator.checkpoint import NeverMediator, WhenToAskMediator, mediator_sizes
    from mediator.env import MediatorConfig
    from mediator.evaluate import episode_schedule, evaluate
    from mediator.vec_env import VecMediatorEnv
    from when2ask_manip.atomic import JsonLines, episodes_log_path
    from when2ask_manip.paths import assets_dir
    from when2ask_manip.planner import Planner
    from when2ask_manip.specs import write_json_atomic

    if args.seed < 0:
        raise ValueError(f"--seed {args.seed} is not allowed; reset seeds are ints >= 0")
    learned = args.method in ("when2ask", "never")
    if learned and args.checkpoint is None:
        name = "never_policy.pt" if args.method == "never" else "when2ask_asking_policy.pt"
        args.checkpoint = assets_dir() / "checkpoints" / name
    if learned and not Path(args.checkpoint).is_file():
        raise ValueError(f"--checkpoint {str(args.checkpoint)!r} does not exist; train one with "
                         f"scripts/train_mediator.py --method {args.method}")
    engine = _engine(args)  # a bad --num-envs fails here, before anything loads
    episode_schedule(args.episodes, args.seed, args.split)
    engine.num_envs = min(engine.num_envs, args.episodes)  # no env without an episode
    policies = {"hardcoded": HardCodedMediator, "always": AlwaysMediator,
                "random": lambda: RandomMediator(0.5, args.seed),
                "when2ask": lambda: WhenToAskMediator(args.checkpoint, args.deterministic),
                "never": lambda: NeverMediator(args.checkpoint, args.deterministic)}
    policy = policies[args.method]()
    never = args.method == "never"
    planner = None if never else Planner(_planner_config(args))
    sizes = mediator_sizes(policy.meta) if learned else {}  # what the policy was trained on
    env = VecMediatorEnv(None if never else planner.plan,
                         MediatorConfig(split=args.split, penalty=args.penalty,
                                        mode="options" if never else "ask", **sizes),
                         actor=args.actor, engine=engine,
                         plan_many=None if never else planner.plan_many)
    log = JsonLines(episodes_log_path(args.json)) if args.json else None
    try:
        report = evaluate(env, policy, args.episodes, args.seed, on_episode=log)
    finally:
        env.close()
        if log is not None:
            log.close()
    if learned and args.deterministic:
        report["method"] += " (argmax)"
    report["actor"] = args.actor
    report["depth_size"] = env.config.depth_size
    report["planner"] = None if never else {
        "model": planner.model_name, "interactions": planner.interactions,
        "cache_hits": planner.cache_hits}
    s = report["summary"]
    print(f"{args.method}: Stage1 {s['stage1_success']['mean']:.1%}  Stage2 "
          f"{s['stage2_success']['mean']:.1%}  Stage3 {s['stage3_success']['mean']:.1%}  "
          f"interactions {s['interactions']['mean']:.2f}  steps {s['steps']['mean']:.0f}")
    if args.json:
        write_json_atomic(args.json, report)
        print(f"wrote {args.json} (episodes as they finished: {log.path})")
    return 0


def _eval_skill(args: argparse.Namespace) -> int:
    from skills.actor import shipped_skill_checkpoint
    from skills.evaluate import evaluate_skill
    from when2ask_manip.atomic import JsonLines, episodes_log_path
    from when2ask_manip.specs import write_json_atomic

    if args.scripted and args.random:
        raise ValueError("--scripted and --random are exclusive: pick one actor")
    actor = ("scripted" if args.scripted else "random" if args.random
             else args.checkpoint or shipped_skill_checkpoint(args.skill))
    from tqdm import tqdm

    log = JsonLines(episodes_log_path(args.out)) if args.out else None
    # delay: a bad input fails before the bar would show, and its error stays one line.
    with tqdm(total=args.episodes, desc=f"eval-skill {args.skill}", unit="ep", delay=2) as bar:
        try:
            report = evaluate_skill(args.skill, actor, args.episodes, args.seed, args.split,
                                    depth_size=args.depth_size, threads=args.torch_threads,
                                    nav_handoff_prob=args.nav_handoff_prob,
                                    num_envs=args.num_envs, workers=args.workers,
                                    progress=lambda record: (
                                        bar.update(), log is not None and log(record)))
        finally:
            if log is not None:
                log.close()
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
    from when2ask_manip.results_table import load_report, results_table

    markdown, csv_text = results_table([load_report(Path(p)) for p in args.results])
    print(markdown)
    if args.csv:
        args.csv.parent.mkdir(parents=True, exist_ok=True)
        args.csv.write_text(csv_text)
        print(f"wrote {args.csv}")
    return 0


def _positive_int(text: str) -> int:
    value = int(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"{value} is not a positive int")
    return value


def _nonneg_int(text: str) -> int:
    value = int(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"{value} is not allowed; it must be an int >= 0")
    return value


def _out_file(*suffixes: str):
    """An output path checked before any work: not a directory, one of `suffixes`, and a
    parent folder that exists or can be made."""
    def parse(text: str) -> Path:
        path = Path(text)
        if path.is_dir():
            raise argparse.ArgumentTypeError(f"{text} is a directory; give a file path")
        if path.suffix.lower() not in suffixes:
            raise argparse.ArgumentTypeError(
                f"{text} has suffix {path.suffix or '(none)'!r}; allowed: {', '.join(suffixes)}")
        for parent in path.absolute().parents:
            if parent.exists():
                if not parent.is_dir():
                    raise argparse.ArgumentTypeError(f"{text}: {parent} is a file, not a folder")
                break
        return path
    return parse


def build_parser() -> argparse.ArgumentParser:
    from when2ask_manip.planner.vocabulary import EVAL_PHRASINGS

    parser = argparse.ArgumentParser(prog="when2ask-manip", description=(
        "Mobile Pick&Place on MuJoCo where a robot learns when to ask an LLM planner."))
    sub = parser.add_subparsers(dest="command", required=True)

    demo = sub.add_parser("demo", help="the paper's comparison on held-out episodes: table, "
                          "curves, hand-off video")
    demo.add_argument("--episodes", type=_positive_int, default=10,
                      help="test episodes per method (10; the paper's protocol: 250)")
    demo.add_argument("--seed", type=_nonneg_int, default=0,
                      help="reset seed of the first episode")
    demo.add_argument("--out-dir", type=Path, default=Path("results/demo"))
    demo.add_argument("--methods", default="hardcoded,always,random,never,when2ask",
                      help="comma-separated subset of the five methods")
    demo.add_argument("--actor", default="scripted", choices=["scripted", "learned"],
                      help="skills: the scripted experts (default: they complete every "
                      "stage they are given; the shipped learned skills still fail often, see "
                      "the README) or the shipped learned checkpoints")
    demo.add_argument("--no-video", action="store_true", help="skip the hand-off video")
    _add_engine_args(demo)
    demo.set_defaults(func=_demo)

    scene = sub.add_parser("render-scene", help="save an RGB picture of an episode's scene")
    scene.add_argument("--split", default="test", choices=["train", "test"])
    scene.add_argument("--spec-index", type=_nonneg_int, default=0)
    scene.add_argument("--seed", type=_nonneg_int, default=0)
    scene.add_argument("--camera", default="third_person",
                       choices=["third_person", "overhead", "head_depth"])
    scene.add_argument("--width", type=_positive_int, default=960)
    scene.add_argument("--height", type=_positive_int, default=720)
    scene.add_argument("--out", type=_out_file(".png", ".jpg", ".jpeg"),
                       default=Path("results/scene.png"))
    scene.set_defaults(func=_render_scene)

    plan = sub.add_parser("plan", help="ask the planner for the next option once")
    plan.add_argument("--facts", required=True, help='JSON list, e.g. \'["apple is visible"]\'')
    plan.add_argument("--current", default=None, help="the running option (fallback)")
    plan.add_argument("--json", action="store_true", help="one JSON object as the last line")
    _add_planner_args(plan)
    plan.set_defaults(func=_plan)

    peval = sub.add_parser("planner-eval", help="accuracy and latency over every situation")
    peval.add_argument("--json", action="store_true", help="one JSON object as the last line")
    peval.add_argument("--out", type=_out_file(".json"), default=None,
                       help="also write the report here")
    peval.add_argument("--phrasings", default=",".join(EVAL_PHRASINGS),
                       help="comma-separated fact wordings to ask in: train, heldout, fresh "
                            "(fresh: written after the shipped adapter, never looked at to tune)")
    _add_planner_args(peval)
    peval.set_defaults(func=_planner_eval)

    serve = sub.add_parser("serve-llm", help="OpenAI-compatible server around the local model")
    serve.add_argument("--host", default="127.0.0.1")
    serve.add_argument("--port", type=int, default=8000, help="0 picks a free port")
    serve.add_argument("--model", default=None)
    serve.add_argument("--untuned", action="store_true")
    serve.add_argument("--adapter", default=None)
    serve.add_argument("--dtype", default="bfloat16", choices=["float32", "bfloat16", "float16"])
    serve.add_argument("--threads", type=_positive_int, default=None)
    serve.add_argument("--scoring", default="branch", choices=["branch", "sequence"],
                       help="how guided_choice chooses (see planner-eval --scoring)")
    serve.set_defaults(func=_serve_llm)

    ev = sub.add_parser("evaluate", help="run an asking policy on seeded held-out episodes")
    ev.add_argument("--method", required=True,
                    choices=["hardcoded", "always", "random", "never", "when2ask"])
    ev.add_argument("--episodes", type=_positive_int, default=20)
    ev.add_argument("--split", default="test", choices=["train", "test"])
    ev.add_argument("--seed", type=_nonneg_int, default=0)
    ev.add_argument("--penalty", type=float, default=0.1, help="lambda of eq. 1")
    ev.add_argument("--json", type=_out_file(".json"), default=None,
                    help="write episodes and summary here")
    ev.add_argument("--checkpoint", type=Path, default=None,
                    help="when2ask / never: policy checkpoint (default: the shipped one)")
    ev.add_argument("--deterministic", action="store_true",
                    help="when2ask, never: most likely action instead of a seeded sample")
    ev.add_argument("--actor", default="scripted", choices=["scripted", "learned"],
                    help="skills: scripted experts or the shipped learned checkpoints")
    _add_engine_args(ev)
    _add_planner_args(ev)
    ev.set_defaults(func=_evaluate)

    es = sub.add_parser("eval-skill", help="success rate of one skill on seeded test episodes")
    es.add_argument("--skill", required=True, choices=["navigate", "pick", "place"])
    es.add_argument("--checkpoint", type=Path, default=None,
                    help="skill checkpoint (default: the shipped one)")
    es.add_argument("--scripted", action="store_true", help="evaluate the scripted expert")
    es.add_argument("--random", action="store_true", help="evaluate uniform random actions")
    es.add_argument("--episodes", type=_positive_int, default=50)
    es.add_argument("--seed", type=_nonneg_int, default=0,
                    help="reset seed of the first episode")
    es.add_argument("--split", default="test", choices=["train", "test"])
    es.add_argument("--json", action="store_true", help="one JSON object as the last line")
    es.add_argument("--out", type=_out_file(".json"), default=None,
                    help="write the report with episodes")
    es.add_argument("--depth-size", type=int, default=None,
                    help="rendered depth side (default: the checkpoint's training size, 128)")
    _add_engine_args(es)
    es.add_argument("--nav-handoff-prob", type=float, default=0.0,
                    help="navigate: share of episodes that start where the chain hands over "
                         "(after the scripted Pick or Place)")
    es.set_defaults(func=_eval_skill)

    table = sub.add_parser("table", help="combine evaluate JSON files into the paper's Table 2")
    table.add_argument("results", nargs="+", help="JSON files written by evaluate --json")
    table.add_argument("--csv", type=_out_file(".csv"), default=None)
    table.set_defaults(func=_table)
    return parser


def main(argv: list[str] | None = None) -> int:
    from when2ask_manip.planner.http_client import PlannerUnavailable

    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except (ValueError, FileNotFoundError, PlannerUnavailable) as err:
        # Bad input or an unreachable server: one clear line, no traceback.
        print(f"when2ask-manip {args.command}: error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())


__all__ = ["build_parser", "main"]
