"""The asking protocol every task's mediator follows: its actions and settings, when a step asks,
eq. 1's penalty, when an answer starts an option, and the observation pieces the tasks share."""

from __future__ import annotations

from collections.abc import Hashable, Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from when2ask_manip.config_args import check_fields, setting

NOT_ASK, ASK = 0, 1
# What an answer cost: kept out of info["plan"], which must repeat for the same seed and
# actions (gymnasium's check_env compares it), and available as the mediator env's last_plan_cost.
PLAN_COST_FIELDS = ("latency_s", "cache_hit", "prompt_tokens", "completion_tokens", "attempts")


def split_plan_record(result: Any) -> tuple[dict | None, dict | None]:
    """A planner result's (answer record for info["plan"], cost record), or (None, None) for a
    stand-in without .to_dict()."""
    if not hasattr(result, "to_dict"):
        return None, None
    record = result.to_dict()
    cost = {k: record.pop(k) for k in PLAN_COST_FIELDS if k in record}
    return record, cost


@dataclass(frozen=True)
class TaskMediatorConfig:
    """The asking protocol's knobs, the same for every task (a task's mediator config adds
    its own fields to these: mediator.env.MediatorConfig for Pick&Place)."""

    penalty: float = setting(0.1, low=0)  # lambda of eq. 1: cost of an ask that returns the
    # current option
    ask_cost: float = setting(0.0, low=0)  # a cost on every ask, on top of eq. 1's penalty on a
    # repeated answer (the learner issue's "authors' reward form"; 0: eq. 1 alone)
    frames: int = setting(5, low=1)  # stacked consecutive frames (the paper's five)
    option_status: bool = False  # add obs["status"]: the running option's termination test
    # (1 if it passed on the last step) and its steps as a share of its time limit
    ask_on_termination: bool = False  # ask whenever the running option's termination test
    # passed on the last step, whatever the policy says (the authors' code: When2Ask asks when
    # its plan finishes and learns the asks in between)
    keep_unless_changed: bool = False  # the policy's ask counts only on a step whose facts
    # differ from the step before's (elsewhere the option is kept whatever it says: an ask
    # with unchanged facts can only repeat the running option), so it decides once per change
    decide_every: int = setting(0, low=0)  # N: the policy's ask counts only on every N-th
    # step of the running option, where the facts differ from those at the last ask (a change
    # not yet acted on); elsewhere the option is kept: it decides *when* to act on a change,
    # at most once every N steps (the oracle's candidates are 10 apart); 0: off
    fact_input: bool = False  # add obs["facts"]: the translator's facts now and at the last
    # ask, each a multi-hot over the task's fact vocabulary, so the policy sees what changed
    mark_forced: bool = False  # add obs["forced"]: 1 where the next step's ask does not
    # depend on the policy (forced_decision); the training policy pins its logits there, so
    # PPO learns from the free decisions alone (mediator/policy.py: DecisionMaskedPolicy)

    def __post_init__(self) -> None:
        check_fields(self)
        if self.decide_every and self.keep_unless_changed:
            raise ValueError(f"decide_every={self.decide_every!r} and keep_unless_changed=True "
                             "are exclusive: one decision per change, or one every N steps "
                             "while a change is pending; set one of them")


def asks(config: TaskMediatorConfig, action: int, info: dict) -> bool:
    """Whether a mediator step asks, given the policy's action and the last step's info (its
    "option", "option_done", "facts_changed"): it must where no option runs, or
    (ask_on_termination) the running option's test passed; else on the policy's ASK, which
    keep_unless_changed counts only where the facts changed, decide_every only every N-th
    step of the option ("option_steps") with a change pending ("facts_pending"). One rule for
    every task."""
    if info.get("option") is None or (config.ask_on_termination and info.get("option_done")):
        return True
    if action != ASK:
        return False
    if config.keep_unless_changed:
        return bool(info.get("facts_changed", True))
    if config.decide_every:
        return (bool(info.get("facts_pending", True))
                and int(info.get("option_steps", 0)) % config.decide_every == 0)
    return True


def forced_decision(config: TaskMediatorConfig, info: dict) -> bool:
    """Whether the next step's ask is the same whatever the policy says (after a step whose
    info is `info`): asks(config, ASK, info) == asks(config, NOT_ASK, info). In mode
    "options" (Never, Pick&Place's) every choice is the policy's."""
    if getattr(config, "mode", "ask") == "options":
        return False
    return asks(config, ASK, info) == asks(config, NOT_ASK, info)


def ask_penalty(config: TaskMediatorConfig, answer: Hashable, running: Hashable | None) -> float:
    """What an ask costs: eq. 1's lambda where the planner's answer repeats the running
    option, plus ask_cost on every ask."""
    return config.ask_cost + (config.penalty if answer == running else 0.0)


def starts_option(planned: Hashable | None, running: Hashable | None, done: bool,
                  restart_ended: bool = True) -> bool:
    """Whether an answer (or, in mode "options", a choice) starts an option afresh: another
    option than the running one, or (restart_ended) the running one again once its
    termination test passed (habitat-lab's high-level policy calls a skill anew); the running
    option named while it still runs goes on (eq. 1's redundant ask)."""
    return planned is not None and (planned != running or (restart_ended and done))


def option_one_hot(options: Sequence[Hashable], option: Hashable | None) -> np.ndarray:
    """(len(options) + 1,) float32: slot 0 for no option, then the options in order."""
    out = np.zeros(len(options) + 1, np.float32)
    out[0 if option is None else 1 + list(options).index(option)] = 1.0
    return out


def status_vector(done_test: bool, option_steps: int, time_limit: int) -> np.ndarray:
    """(2,) float32: the running option's termination test on the last step, and its steps as
    a share of its time limit (capped at 1)."""
    return np.array([float(done_test), min(1.0, option_steps / time_limit)], np.float32)


def forced_vector(config: TaskMediatorConfig, info: dict) -> np.ndarray:
    """(1,) float32: obs["forced"], 1 where the next step's ask does not depend on the policy."""
    return np.array([float(forced_decision(config, info))], np.float32)


class FactsWatch:
    """Whether the translator's facts changed since the step before, and whether they differ
    from those at the last ask (`pending`: a change not yet acted on), as sets: their order
    and repeats do not count; the first facts of an episode count as changed."""

    def __init__(self) -> None:
        self.last: frozenset[str] | None = None
        self.changed = True
        self.asked: frozenset[str] | None = None  # the facts when the planner was last asked

    def see(self, facts: Iterable[str]) -> bool:
        now = frozenset(facts)
        self.changed = self.last is None or now != self.last
        self.last = now
        return self.changed

    def ask(self) -> None:
        """The planner is asked on the facts seen last."""
        self.asked = self.last

    @property
    def pending(self) -> bool:
        return self.asked is None or self.last != self.asked

    def get_state(self) -> tuple:
        return self.last, self.changed, self.asked

    @classmethod
    def from_state(cls, state: tuple) -> FactsWatch:
        watch = cls()
        watch.last, watch.changed, watch.asked = state
        return watch


def fact_multi_hot(vocabulary: Sequence[str], facts: Iterable[str]) -> np.ndarray:
    """(len(vocabulary),) float32: 1 for each vocabulary fact among `facts` (fact_input's
    halves; a fact outside the vocabulary is not represented)."""
    present = set(facts)
    return np.array([f in present for f in vocabulary], np.float32)


# An episode's asks by whether the policy could have kept instead (forced: no option runs, or
# asks at termination after the option's test passed) and whether the answer repeated the
# running option (repeat) or named another (new): each core's record "asks".
ASK_KINDS = ("forced_new", "forced_repeat", "free_new", "free_repeat")


def ask_kind(config: TaskMediatorConfig, info: dict, answer: Hashable,
             running: Hashable | None) -> str:
    """The ASK_KINDS entry of an ask taken on a step whose decision info is `info`."""
    forced = "forced" if forced_decision(config, info) else "free"
    return f"{forced}_{'repeat' if answer == running else 'new'}"


class AskingCore:
    """What every task's core (mdp.MediatorCoreProtocol) does the same, written once: one
    episode's ask accounting (the count, the asks by kind, the facts watch, the facts the last
    ask read) with eq. 1's penalty, and the observation keys the protocol adds (status, facts,
    forced). A core sets `config` and `fact_vocabulary` and has `option` and
    `decision_info()`."""

    config: TaskMediatorConfig
    fact_vocabulary: Sequence[str]

    def reset_asks(self) -> None:
        """A new episode: no ask yet, no facts seen or read."""
        self.interactions = 0
        self.ask_kinds = dict.fromkeys(ASK_KINDS, 0)  # this episode's asks by ASK_KINDS
        self._watch = FactsWatch()  # whether the last step's facts were new
        self._asked_facts = np.zeros(len(self.fact_vocabulary), np.float32)  # none read yet

    def count_ask(self, planned: Hashable, facts_read) -> float:
        """An ask answered `planned`: counted, by kind on the step's decision info (nothing has
        changed yet), the watch told, the facts it read kept where fact_input
        (`facts_read()`: the vocabulary facts of this state); returns its eq. 1 penalty."""
        self.ask_kinds[ask_kind(self.config, self.decision_info(), planned, self.option)] += 1
        self.interactions += 1
        self._watch.ask()
        if self.config.fact_input:
            self._asked_facts = fact_multi_hot(self.fact_vocabulary, facts_read())
        return ask_penalty(self.config, planned, self.option)

    def protocol_obs(self, obs: dict, done_test: bool, option_steps: int, time_limit: int,
                     facts_now) -> dict[str, np.ndarray]:
        """`obs` with the keys the config asks for: "status" (2,) from the running option's
        test and its steps of `time_limit`; "facts" (2 * len(vocabulary),), `facts_now()`
        and those at the last ask; "forced" (1,)."""
        if self.config.option_status:
            obs["status"] = status_vector(done_test, option_steps, time_limit)
        if self.config.fact_input:
            obs["facts"] = np.concatenate(
                [fact_multi_hot(self.fact_vocabulary, facts_now()), self._asked_facts])
        if self.config.mark_forced:
            obs["forced"] = forced_vector(self.config, self.decision_info())
        return obs
