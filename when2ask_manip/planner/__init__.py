"""The LLM planner: vocabulary, prompts, backends (local transformers, HTTP), cache, costs."""

from when2ask_manip.planner.planner import Planner, PlannerConfig, PlanResult

__all__ = ["PlanResult", "Planner", "PlannerConfig"]
