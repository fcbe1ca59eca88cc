"""Prompt templates: task instruction, few-shot turns, and the observation as a Python list."""

from __future__ import annotations

import json
from dataclasses import dataclass

from when2ask_manip.options import Option
from when2ask_manip.paths import asset_path

Message = dict[str, str]
FEW_SHOT_TEMPLATE = "pickplace_v1"  # few-shot prompt, for any model without the adapter
TUNED_TEMPLATE = "pickplace_tuned_v1"  # the prompt the shipped LoRA adapter is tuned for


@dataclass(frozen=True)
class PromptTemplate:
    """A chat prompt: system instruction, example turns, then the current observation."""

    name: str  # file stem under assets/prompts/
    instruction: str  # the task instruction (system message)
    examples: tuple[tuple[tuple[str, ...], str], ...]  # (facts, answer option name) pairs

    @classmethod
    def load(cls, name: str = FEW_SHOT_TEMPLATE) -> PromptTemplate:
        data = json.loads(asset_path("prompts", f"{name}.json").read_text())
        examples = tuple((tuple(e["facts"]), Option.from_name(e["answer"]).value)
                         for e in data["examples"])
        return cls(name=name, instruction=data["instruction"], examples=examples)

    @staticmethod
    def observation(facts: list[str]) -> str:
        """The user turn: the observation as a Python list literal (the paper's format)."""
        return f"Observation: {list(facts)!r}\nNext skill:"

    def messages(self, facts: list[str]) -> list[Message]:
        """Chat messages ending with the user turn that asks for the next skill."""
        return chat(self.instruction, [(self.observation(list(f)), a) for f, a in self.examples],
                    self.observation(facts))


def chat(instruction: str, turns: list[tuple[str, str]], question: str) -> list[Message]:
    """The system instruction, (user, assistant) example turns, then the user's question."""
    out: list[Message] = [{"role": "system", "content": instruction}]
    for user, assistant in turns:
        out += [{"role": "user", "content": user}, {"role": "assistant", "content": assistant}]
    out.append({"role": "user", "content": question})
    return out


def render_plain(messages: list[Message]) -> str:
    """A template-free rendering for models without a chat template (and for logs)."""
    parts = [f"{m['role'].capitalize()}: {m['content']}" for m in messages]
    return "\n".join(parts) + "\nAssistant:"
