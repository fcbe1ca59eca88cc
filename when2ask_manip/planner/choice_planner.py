"""A planner over any task's skills: the LLM scores the skills a question lists (MiniGrid)."""

from __future__ import annotations

import json
import time
from dataclasses import dataclass

from when2ask_manip.paths import asset_path
from when2ask_manip.planner.prompts import Message, chat


@dataclass(frozen=True)
class ChoicePrompt:
    """A chat prompt whose questions list the skills to choose from: instruction, example
    turns, then the current observation."""

    name: str  # file stem under assets/prompts/
    instruction: str  # the task instruction (system message)
    examples: tuple[tuple[tuple[str, ...], tuple[str, ...], str], ...]  # (facts, skills, answer)

    @classmethod
    def load(cls, name: str) -> ChoicePrompt:
        path = asset_path("prompts", f"{name}.json")
        if not path.is_file():
            raise FileNotFoundError(f"no prompt {name!r} (looked for {path})")
        data = json.loads(path.read_text())
        examples = []
        for e in data["examples"]:
            if e["answer"] not in e["skills"]:
                raise ValueError(f"prompt {name}: answer {e['answer']!r} is not one of its "
                                 f"skills {e['skills']}")
            examples.append((tuple(e["facts"]), tuple(e["skills"]), e["answer"]))
        return cls(name=name, instruction=data["instruction"], examples=tuple(examples))

    @staticmethod
    def question(facts: list[str], skills: list[str]) -> str:
        return f"Observation: {list(facts)!r}\nSkills: {list(skills)!r}\nNext skill:"

    def messages(self, facts: list[str], skills: list[str]) -> list[Message]:
        return chat(self.instruction, [(self.question(list(f), list(s)), a)
                                       for f, s, a in self.examples], self.question(facts, skills))


@dataclass(frozen=True)
class ChoiceResult:
    """One answer: the skill and what it cost."""

    option: str
    latency_s: float
    cache_hit: bool

    def to_dict(self) -> dict:
        return {"option": self.option, "latency_s": self.latency_s, "cache_hit": self.cache_hit}


class ChoicePlanner:
    """`planner(facts, current, skills)` -> ChoiceResult: the skill the LLM scores highest
    among `skills` (constrained choice, one forward pass; the bundled SmolLM2 by default).
    Answers are cached by (facts, skills): a task with few distinct observations pays for
    each once."""

    def __init__(self, prompt: ChoicePrompt, model=None, adapter: str | None = None,
                 dtype: str = "auto", threads: int | None = None) -> None:
        from when2ask_manip.planner.local_model import LocalModel

        self.prompt = prompt
        self.model = model if model is not None else LocalModel(
            None, dtype=dtype, adapter=adapter, threads=threads)
        self.model_name = self.model.name
        self.cache: dict[tuple, str] = {}
        self.interactions = 0
        self.cache_hits = 0

    def describe(self) -> dict:
        """What an evaluation report records of the planner."""
        return {"model": self.model_name, "prompt": self.prompt.name,
                "interactions": self.interactions, "cache_hits": self.cache_hits}

    def __call__(self, facts: list[str], current: str | None, skills: list[str]
                 ) -> ChoiceResult:
        if not skills:
            raise ValueError("skills is empty; the planner needs at least one to choose from")
        start = time.perf_counter()
        self.interactions += 1
        key = (tuple(facts), tuple(skills))
        hit = key in self.cache
        if hit:
            self.cache_hits += 1
        else:
            scores, _ = self.model.score(self.prompt.messages(facts, skills), list(skills))
            self.cache[key] = skills[max(range(len(skills)), key=scores.__getitem__)]
        return ChoiceResult(self.cache[key], time.perf_counter() - start, hit)
