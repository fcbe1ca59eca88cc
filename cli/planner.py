"""The planner's commands (plan, planner-eval, serve-llm) and its flags, generated from
PlannerConfig."""

from __future__ import annotations

import argparse
import json
import tempfile
from dataclasses import dataclass, replace
from pathlib import Path

from when2ask_manip.cli.args import out_file
from when2ask_manip.config_args import add_config_args, config_from_args, setting
from when2ask_manip.planner.free_phrasings import TEMPLATES
from when2ask_manip.planner.planner import PlannerConfig
from when2ask_manip.planner.vocabulary import EVAL_PHRASINGS

# The spellings these flags had before they were generated from PlannerConfig (docs use them).
PLANNER_ALIASES = {"--untuned": ("tuned", False), "--lenient": ("read_facts", "free"),
                   "--cache": "cache_path", "--timeout": "timeout_s"}
SERVED_FIELDS = ("model", "tuned", "adapter", "scoring", "dtype", "threads")  # serve-llm's


def add_planner_args(p: argparse.ArgumentParser, only: tuple[str, ...] | None = None) -> None:
    """PlannerConfig's fields as flags (`only`: a subset), in a group of their own."""
    g = p.add_argument_group("planner (PlannerConfig)")
    aliases = {flag: target for flag, target in PLANNER_ALIASES.items()
               if only is None or (target if isinstance(target, str) else target[0]) in only}
    add_config_args(g, PlannerConfig, only=only, aliases=aliases, check_bounds=True)


def planner_config(args: argparse.Namespace) -> PlannerConfig:
    return config_from_args(PlannerConfig, args)


def _plan(args: argparse.Namespace) -> int:
    from when2ask_manip.options import Option
    from when2ask_manip.planner import Planner
    from when2ask_manip.planner.planner import read_planner_facts

    try:
        facts = json.loads(args.facts)
    except json.JSONDecodeError as err:
        raise ValueError(f"--facts {args.facts!r} is not a JSON list of strings ({err})") from err
    current = Option.from_name(args.current) if args.current else None
    config = planner_config(args)
    read = read_planner_facts(facts, config.read_facts)  # before the model loads: fail fast
    planner = Planner(config)
    result = planner.plan(facts, current)
    if config.log_prompts:
        print(result.prompt)
    record = result.to_dict()
    record["prompt"] = result.prompt if config.log_prompts else None
    record["facts_read"] = read
    if config.read_facts == "free" and not args.json:
        print(f"read as: {read}")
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
    from when2ask_manip.atomic import write_json_atomic
    from when2ask_manip.planner import Planner
    from when2ask_manip.planner.evaluate import (
        eval_queries,
        evaluate_planner,
        format_report,
        load_training_facts,
    )

    phrasings = tuple(args.phrasings.split(","))
    eval_queries(phrasings)  # a bad wording name fails here, before the model loads
    config = planner_config(args)
    free = [p for p in phrasings if p in TEMPLATES]
    if free and config.read_facts == "vocabulary":
        raise ValueError(f"--phrasings {','.join(free)} is free-form text, which "
                         "--read-facts vocabulary refuses: add --read-facts free (the reader) "
                         "or --read-facts raw (the LLM reads it as written)")
    with tempfile.TemporaryDirectory() as tmp:
        # A fresh cache file: the first pass must be uncached, the second all hits.
        planner = Planner(replace(config, cache_path=str(Path(tmp) / "cache.json")))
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

    config = planner_config(args)  # the served fields' checks, before the port is bound
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(message)s")
    adapter = config.adapter
    if adapter is None and config.model is None and config.tuned:
        adapter = shipped_adapter()
    # Bound before the model loads: a busy port is one line, at once.
    server = LLMServer(None, args.host, args.port, scoring=config.scoring)
    model = LocalModel(config.model, dtype=config.dtype, adapter=adapter,
                       threads=config.threads)
    server.model = model
    print(f"serving {model.name} at http://{args.host}:{server.server_port}/v1", flush=True)
    try:
        server.serve_forever()
    except KeyboardInterrupt:
        pass
    finally:
        server.server_close()
    return 0


@dataclass(frozen=True)
class PlanFlags:
    """plan's own settings (the planner's: PlannerConfig)."""

    facts: str | None = None  # JSON list, e.g. '["apple is visible"]' (required)
    current: str | None = None  # the running option (fallback)
    json: bool = False  # one JSON object as the last line


@dataclass(frozen=True)
class PlannerEvalFlags:
    """planner-eval's own settings (the planner's: PlannerConfig)."""

    json: bool = False  # one JSON object as the last line
    out: Path | None = None  # also write the report here (.json)
    # comma-separated fact wordings to ask in: train, heldout, fresh (fresh: written after the
    # shipped adapter, never looked at to tune); free, free_fresh, free_caption: 320 free-form
    # lists each (negations, paraphrases, off-task facts; need --read-facts free or raw)
    phrasings: str = ",".join(EVAL_PHRASINGS)


@dataclass(frozen=True)
class ServeFlags:
    """serve-llm's own settings (the served model's: PlannerConfig's SERVED_FIELDS)."""

    host: str = "127.0.0.1"  # the address to listen on
    port: int = setting(8000, low=0, high=65535)  # the port (0 picks a free one)


def register(sub: argparse._SubParsersAction) -> None:
    plan = sub.add_parser("plan", help="ask the planner for the next option once")
    add_config_args(plan, PlanFlags, required=("facts",))
    add_planner_args(plan)
    plan.set_defaults(func=_plan)

    peval = sub.add_parser("planner-eval", help="accuracy and latency over every situation")
    add_config_args(peval, PlannerEvalFlags, types={"out": out_file(".json")})
    add_planner_args(peval)
    peval.set_defaults(func=_planner_eval)

    serve = sub.add_parser("serve-llm", help="OpenAI-compatible server around the local model")
    add_config_args(serve, ServeFlags, check_bounds=True)
    add_planner_args(serve, only=SERVED_FIELDS)
    serve.set_defaults(func=_serve_llm)
