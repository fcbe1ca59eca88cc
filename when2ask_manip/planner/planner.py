"""The LLM planner: facts in, next option out, with a cost record for every interaction."""

from __future__ import annotations

import logging
import os
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import asdict, dataclass

from when2ask_manip.config_args import check_fields, setting
from when2ask_manip.options import TASK_ORDER, Option
from when2ask_manip.paths import assets_dir
from when2ask_manip.planner.cache import ResponseCache, cache_key
from when2ask_manip.planner.free_facts import read_free_facts
from when2ask_manip.planner.grammar import choice_grammar
from when2ask_manip.planner.local_model import DTYPES
from when2ask_manip.planner.option_tree import SCORINGS
from when2ask_manip.planner.parsing import parse_option
from when2ask_manip.planner.prompts import (
    FEW_SHOT_TEMPLATE,
    TUNED_TEMPLATE,
    PromptTemplate,
    render_plain,
)
from when2ask_manip.planner.vocabulary import validate_facts

BACKENDS = ("transformers", "http")
CHOICES = ("score", "generate")
HTTP_SCORING = ("guided_choice", "grammar", "logprobs")
FACT_READINGS = ("vocabulary", "free", "raw")
ADAPTER_DIR = "planner/smollm2_lora_v3"  # under assets/: the shipped fine-tuned adapter
OPTION_NAMES = [o.value for o in Option]
log = logging.getLogger(__name__)


def shipped_adapter() -> str | None:
    """The LoRA adapter shipped for the bundled model, or None (with a warning) if absent."""
    shipped = assets_dir() / ADAPTER_DIR
    if (shipped / "adapter_config.json").is_file():
        return str(shipped)
    log.warning("no shipped planner adapter at %s: using the untuned model", shipped)
    return None


@dataclass(frozen=True)
class PlannerConfig:
    """How the planner reaches its LLM and decides."""

    backend: str = setting("transformers", choices=BACKENDS)  # "transformers" (local) or
    # "http" (an OpenAI-compatible server)
    model: str | None = None  # local model folder / server model name; None = bundled SmolLM2
    tuned: bool = True  # with the bundled model: load the shipped LoRA adapter and its prompt
    adapter: str | None = None  # a LoRA adapter folder to apply instead of the shipped one
    template: str | None = None  # prompt file under assets/prompts/; None = the model's default
    choice: str = setting("score", choices=CHOICES)  # "score": likelihood over the options;
    # "generate": parse free text
    scoring: str = setting("branch", choices=SCORINGS)  # transformers + score: "branch"
    # (constrained-decoding probability, read at the tokens where the options part ways) or
    # "sequence" (full log-likelihood)
    max_retries: int = setting(2, low=0)  # re-asks after a reply that names no option, then
    # the fallback
    read_facts: str = setting("vocabulary", choices=FACT_READINGS)  # "vocabulary": refuse
    # facts outside its phrasings; "free": map free-form facts (negations, paraphrases) onto
    # it, drop off-task ones, refuse what it cannot read (free_facts.py); "raw": pass the
    # facts to the LLM as written
    cache_path: str | None = None  # JSON file shared by processes; None = in memory only
    log_prompts: bool = False  # log (and return) the exact prompt of every query
    base_url: str | None = None  # http: server URL; default $WHEN2ASK_LLM_URL
    api_key: str | None = None  # http: bearer token; default $WHEN2ASK_LLM_API_KEY
    timeout_s: float = setting(30.0, low=1e-3, high=1e6)  # http: per-request timeout
    http_retries: int = setting(2, low=0)  # http: retries after a transport error or HTTP 5xx
    http_scoring: str = setting("guided_choice", choices=HTTP_SCORING)  # http + score: vLLM's
    # guided_choice, "grammar" (llama.cpp's GBNF grammar field) or "logprobs"
    # (/v1/completions echo log-probabilities)
    dtype: str = setting("auto", choices=DTYPES)  # transformers: weight dtype ("auto":
    # bfloat16 on a CPU with AVX-512, else float32, the faster here)
    threads: int | None = setting(None, low=1)  # transformers: torch threads (None = torch's
    # default)

    def __post_init__(self) -> None:
        check_fields(self)


def read_planner_facts(facts: list[str], reading: str) -> list[str]:
    """The facts the LLM is shown, read as `reading` says (PlannerConfig.read_facts)."""
    if reading == "free":
        return list(read_free_facts(facts).facts)
    return validate_facts(facts, strict=reading == "vocabulary")


@dataclass(frozen=True)
class PlanResult:
    """One interaction with the planner and what it cost."""

    option: Option  # the chosen option
    raw: str  # the model's reply (for scoring: the best-scoring option's name)
    latency_s: float  # wall time of this call, cache lookups included
    prompt_tokens: int  # tokens read (0 on a cache hit)
    completion_tokens: int  # tokens produced or scored (0 on a cache hit)
    cache_hit: bool  # answered from the cache
    fallback: bool  # no valid option after the retries: kept the current option
    attempts: int  # model calls made (0 on a cache hit)
    prompt: str | None = None  # the exact prompt, when log_prompts is on

    def to_dict(self) -> dict:
        d = asdict(self)
        d["option"] = self.option.value
        return d


class Planner:
    """`plan(facts, current)` -> PlanResult; every call counts as one interaction."""

    def __init__(self, config: PlannerConfig | None = None) -> None:
        self.config = config or PlannerConfig()
        c = self.config
        self.interactions = 0
        self.cache_hits = 0
        self.fallbacks = 0  # answers that named no option after the retries (current kept)
        self.unconstrained_replies = 0  # guided_choice replies that were not one of the options
        self.cache = ResponseCache(c.cache_path)
        self._lock = threading.Lock()  # counters and cache, for plan_many's threads
        self._local = self._http = None
        adapter = c.adapter
        if c.backend == "transformers":
            from when2ask_manip.planner.local_model import LocalModel

            if adapter is None and c.model is None and c.tuned:
                adapter = shipped_adapter()
            self._local = LocalModel(c.model, dtype=c.dtype, adapter=adapter, threads=c.threads)
            self.model_name = self._local.name
        else:
            from when2ask_manip.planner.http_client import OpenAIClient

            url = c.base_url or os.environ.get("WHEN2ASK_LLM_URL")
            if not url:
                raise ValueError("the http backend needs a server URL: --base-url or "
                                 "$WHEN2ASK_LLM_URL (e.g. http://127.0.0.1:8000/v1)")
            self.model_name = c.model or os.environ.get("WHEN2ASK_LLM_MODEL", "default")
            self._http = OpenAIClient(url, self.model_name,
                                      c.api_key or os.environ.get("WHEN2ASK_LLM_API_KEY"),
                                      timeout_s=c.timeout_s, retries=c.http_retries)
        # The tuned prompt goes with the bundled model and its adapter, locally or served by
        # `serve-llm` (http without --model); any other model gets the few-shot prompt.
        self.adapter = adapter if c.backend == "transformers" else None  # LoRA folder in use
        tuned_default = c.model is None and (adapter is not None if c.backend == "transformers"
                                             else c.tuned)
        self.template = PromptTemplate.load(
            c.template or (TUNED_TEMPLATE if tuned_default else FEW_SHOT_TEMPLATE))

    @property
    def mode(self) -> str:
        """How the answers were really chosen so far: the configured rule, or "generate" once
        a server answered guided_choice with text outside the options (it ignored the
        constraint, as llama.cpp's server does, and the reply was parsed as free text)."""
        if self.config.choice == "generate":
            return "generate"
        if self._http is not None and self.unconstrained_replies:
            return f"generate (the server ignored {self.config.http_scoring})"
        return f"score/{self.scoring}"

    @property
    def scoring(self) -> str:
        """The scoring rule in use: `scoring` locally, `http_scoring` over HTTP."""
        return self.config.scoring if self._local is not None else self.config.http_scoring

    def plan(self, facts: list[str], current: Option | None = None) -> PlanResult:
        """The next option for an observation. A reply naming no option is re-asked up to
        max_retries times; then the current option is kept (Navigate(table) before any) and
        the result says fallback=True."""
        start = time.perf_counter()
        facts = read_planner_facts(facts, self.config.read_facts)
        with self._lock:
            self.interactions += 1
        messages = self.template.messages(facts)
        prompt = render_plain(messages)
        if self.config.log_prompts:
            log.info("planner prompt:\n%s", prompt)
        how = self.config.choice
        if how == "score":  # each scoring rule may choose differently
            how += "/" + self.scoring
        key = cache_key(self.config.backend, f"{self.model_name}/{self.template.name}/{how}",
                        prompt)
        with self._lock:
            hit = self.cache.get(key)
            if hit is not None:
                self.cache_hits += 1
        if hit is not None:
            return PlanResult(Option.from_name(hit["option"]), hit["raw"],
                              time.perf_counter() - start, 0, 0, True, hit["fallback"], 0,
                              prompt if self.config.log_prompts else None)
        option, raw, n_prompt, n_completion, attempts = None, "", 0, 0, 0
        for attempt in range(self.config.max_retries + 1):
            attempts += 1
            ask = messages if attempt == 0 else [*messages[:-1], {
                "role": "user", "content": messages[-1]["content"] + " Answer with exactly one "
                f"of: {', '.join(OPTION_NAMES)}."}]
            raw, p, q = self._ask(ask)
            n_prompt, n_completion = n_prompt + p, n_completion + q
            option = parse_option(raw)
            if option is not None:
                break
        fallback = option is None
        if fallback:
            option = current or TASK_ORDER[0]
        with self._lock:
            self.fallbacks += fallback
            self.cache.put(key, {"option": option.value, "raw": raw, "fallback": fallback})
        return PlanResult(option, raw, time.perf_counter() - start, n_prompt, n_completion,
                          False, fallback, attempts, prompt if self.config.log_prompts else None)

    def plan_many(self, queries: list[tuple[list[str], Option | None]]) -> list[PlanResult]:
        """`plan` for the asks of several envs in one step (each counts as an interaction).
        Distinct observations are answered first, concurrently over HTTP (the server batches
        them) and one after another locally; repeats then come from the cache."""
        firsts: dict[tuple, int] = {}
        for i, (facts, current) in enumerate(queries):
            firsts.setdefault((tuple(facts), current), i)
        order = list(firsts.values())
        results: dict[int, PlanResult] = {}
        if self._http is not None and len(order) > 1:
            with ThreadPoolExecutor(max_workers=min(8, len(order))) as pool:
                for i, r in zip(order, pool.map(lambda i: self.plan(*queries[i]), order),
                                strict=True):
                    results[i] = r
        else:
            for i in order:
                results[i] = self.plan(*queries[i])
        return [results[i] if i in results else self.plan(*q) for i, q in enumerate(queries)]

    def _ask(self, messages: list[dict]) -> tuple[str, int, int]:
        if self._local is not None:
            if self.config.choice == "score":
                scores, n_prompt = self._local.score(messages, OPTION_NAMES,
                                                     self.config.scoring)
                best = max(range(len(scores)), key=scores.__getitem__)
                return OPTION_NAMES[best], n_prompt, len(OPTION_NAMES)
            return self._local.generate(messages)
        if self.config.choice == "score" and self.config.http_scoring == "logprobs":
            # The space opens each candidate, so the first option token (" Navigate") starts
            # at the prompt's end and is counted (byte-pair tokens carry their leading space).
            scores, n_prompt = self._http.score(  # type: ignore[union-attr]
                render_plain(messages), [" " + name for name in OPTION_NAMES])
            best = max(range(len(scores)), key=scores.__getitem__)
            return OPTION_NAMES[best], n_prompt, len(OPTION_NAMES)
        constrained = self.config.choice == "score"
        by_grammar = constrained and self.config.http_scoring == "grammar"
        text, usage = self._http.chat(  # type: ignore[union-attr]
            messages, guided_choice=OPTION_NAMES if constrained and not by_grammar else None,
            grammar=choice_grammar(OPTION_NAMES) if by_grammar else None)
        if constrained and text.strip() not in OPTION_NAMES:
            with self._lock:
                self.unconstrained_replies += 1
                first = self.unconstrained_replies == 1
            if first:
                log.warning("the LLM server at %s answered %s with %r, not one of the "
                            "options: it does not constrain its output (llama.cpp's server "
                            "ignores guided_choice; use --http-scoring grammar there), so "
                            "replies are parsed as free text", self._http.base_url,
                            self.config.http_scoring, text[:80])
        return text, int(usage.get("prompt_tokens", 0)), int(usage.get("completion_tokens", 0))
