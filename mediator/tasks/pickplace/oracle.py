"""The oracle headroom row: privileged lookahead that switches options early where that pays.

At each step where the running option has not passed its termination test and the planner's
answer for the current facts differs from it (a candidate; candidates at least
`CHECK_EVERY` steps apart), the oracle saves the whole episode state and compares "switch
now" (ask) with "keep" (Hard-coded's action there), each rolled out to the episode's end with
Hard-coded as the continuation, and takes the better (the higher stage reached; ties: keep).
Everything is deterministic (the learned skills act by their mean, the planner decodes
greedily), so "keep" continued by Hard-coded is the trajectory already run: only the "switch"
branches are new rollouts. The first candidate whose switch is strictly better is taken; the
search goes on along the new trajectory. The result is a lower bound on what a perfect asking
policy reaches, and never below the Hard-coded trajectory it starts from. Each episode's
record lists its candidates (`oracle_candidates`: the asking policy's own inputs there — the
running option, its step, the facts, the latest sensors — and the stage "switch" and "keep"
reached), the data of the learner issue's "is the information there?" probe.

The rollouts run on the rollout engine's envs as lanes: any lane restores any saved state
(VecMediatorEnv.snapshot / restore), so the switch branches of many episodes step together
with one batched learned-skill forward per step.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

from when2ask_manip.mediator.protocol import ASK, NOT_ASK
from when2ask_manip.mediator.tasks.pickplace.vec_env import Reset, VecMediatorEnv
from when2ask_manip.options import Option
from when2ask_manip.task import SENSOR_DIM, SENSOR_NAMES

CHECK_EVERY = 10  # mediator steps between two candidates of one trajectory


@dataclass
class _Job:
    """One rollout: from a fresh episode (state None) or a saved state, with an ask first
    (a switch branch), then Hard-coded to the episode's end."""

    episode: int
    state: dict | None
    switch: bool
    step: int = 0  # the mediator step it starts at
    generation: int = 0  # the episode's trajectory it branches from (stale once replaced)
    candidates: list[tuple[int, dict]] = field(default_factory=list)  # (step, state)
    inputs: dict[int, dict] = field(default_factory=dict)  # candidate step -> policy inputs
    last_candidate: int = -CHECK_EVERY
    steps_run: int = 0
    record: dict | None = None
    sensors: object = None  # the latest observation's stacked sensors (read at a candidate)


@dataclass
class _Episode:
    reset: Reset
    record: dict | None = None  # the current trajectory's record
    generation: int = 0
    candidates: list[tuple[int, dict]] = field(default_factory=list)
    results: dict[int, dict] = field(default_factory=dict)  # candidate step -> switch record
    inputs: dict[int, dict] = field(default_factory=dict)  # the trajectory's candidates' inputs
    candidate_log: list[dict] = field(default_factory=list)  # every candidate judged
    rollouts: int = 0
    rollout_steps: int = 0
    switches: list[int] = field(default_factory=list)  # the steps it switched at
    hardcoded_stage: int = -1  # the stage its first (Hard-coded) trajectory reached
    done: bool = False


def stage_reached(record: dict) -> int:
    return 3 if record["stage3"] else 2 if record["stage2"] else 1 if record["stage1"] else 0


def hardcoded_action(info: dict) -> int:
    return ASK if info.get("option") is None or info.get("option_done") else NOT_ASK


class OracleSearch:
    """Runs the oracle over an episode schedule on `env` (a VecMediatorEnv whose schedule
    this search owns); `plan_many` answers the candidate checks (the env's planner)."""

    name = "oracle"

    def __init__(self, env: VecMediatorEnv,
                 plan_many: Callable[[list[tuple[list[str], Option | None]]], list]) -> None:
        self.env, self.plan_many = env, plan_many

    def run(self, schedule: Sequence[Reset], progress: Callable[[dict], None] | None = None
            ) -> list[dict]:
        env = self.env
        env.clear_schedule()
        episodes = [_Episode(reset) for reset in schedule]
        queue: list[_Job] = []  # waiting jobs, earliest episode and step first
        lanes: dict[int, _Job] = {}
        next_episode = 0
        finished = 0
        while finished < len(episodes):
            free = [k for k in range(env.num_envs) if k not in lanes]
            # Fill free lanes: waiting branches first, then new episodes.
            queue.sort(key=lambda j: (j.episode, j.step))
            starts: dict[int, Reset] = {}
            restores: dict[int, dict] = {}
            for k in free:
                if queue:
                    job = queue.pop(0)
                    restores[k] = job.state
                elif next_episode < len(episodes):
                    job = _Job(next_episode, None, False)
                    starts[k] = episodes[next_episode].reset
                    next_episode += 1
                else:
                    break
                lanes[k] = job
            if restores:
                env.restore(restores)
                for k in restores:
                    lanes[k].state = None  # held by the lane now; free its memory
            if starts:
                env.start_episodes(starts)
            if not lanes:
                raise RuntimeError("the oracle has unfinished episodes but nothing to run")
            for k, job in self._step(lanes).items():
                if k not in lanes:  # dropped by an earlier episode's absorb this step
                    continue
                del lanes[k]
                ep = episodes[job.episode]
                ep.rollouts += 1
                ep.rollout_steps += job.steps_run
                done = self._absorb(ep, job, queue)
                for j in [j for j, other in lanes.items() if other.episode == job.episode
                          and (done or other.generation != ep.generation)]:
                    del lanes[j]  # a branch off a trajectory the search has left: drop it
                if done:
                    finished += 1
                    rec = dict(ep.record)
                    rec.update(oracle_candidates=ep.candidate_log,
                               oracle_switches=ep.switches, oracle_rollouts=ep.rollouts,
                               oracle_rollout_steps=ep.rollout_steps,
                               oracle_hardcoded_stage=ep.hardcoded_stage)
                    ep.record = rec
                    if progress is not None:
                        progress(rec)
        return [e.record for e in episodes]

    def _step(self, lanes: dict[int, _Job]) -> dict[int, _Job]:
        """One step of every lane: candidate checks and saves first, then the action.
        Returns the jobs whose episode ended."""
        env = self.env
        check = []
        for k, job in lanes.items():
            option, info, _ = env.track(k)
            step = job.step + job.steps_run
            starting_switch = job.switch and job.steps_run == 0
            if (option is not None and not info.get("option_done") and not starting_switch
                    and step - job.last_candidate >= CHECK_EVERY):
                check.append(k)
        if check:
            answers = self.plan_many([(env.track(k)[2], env.track(k)[0]) for k in check])
            differ = [(k, a) for k, a in zip(check, answers, strict=True)
                      if a.option is not env.track(k)[0]]
            if differ:
                states = env.snapshot([k for k, _ in differ])
                for k, answer in differ:
                    job = lanes[k]
                    step = job.step + job.steps_run
                    job.candidates.append((step, states[k]))
                    job.last_candidate = step
                    option, info, facts = env.track(k)
                    job.inputs[step] = {
                        "step": step, "option": option.value, "answer": answer.option.value,
                        "option_steps": int(info.get("option_steps", 0)),
                        "facts": sorted(facts),
                        "sensors": None if job.sensors is None else dict(zip(
                            SENSOR_NAMES, map(float, job.sensors[-SENSOR_DIM:]),
                            strict=True))}
        actions = {}
        for k, job in lanes.items():
            info = env.track(k)[1]
            actions[k] = ASK if (job.switch and job.steps_run == 0) else hardcoded_action(info)
        out = env.step_envs(actions)
        ended = {}
        for k, job in lanes.items():
            job.steps_run += 1
            obs, _, done, info = out[k]
            job.sensors = obs["sensors"]  # kept as it is: only a candidate reads it
            if done:
                job.record = info["episode_record"]
                ended[k] = job
        return ended

    def _absorb(self, ep: _Episode, job: _Job, queue: list[_Job]) -> bool:
        """A finished rollout; True when its episode's search is over."""
        if not job.switch:  # the Hard-coded trajectory the search starts from
            ep.record, ep.hardcoded_stage = job.record, stage_reached(job.record)
            self._branch(ep, job, queue)
        elif job.generation == ep.generation:
            ep.results[job.step] = job
            ep.candidate_log.append({**ep.inputs.get(job.step, {"step": job.step}),
                                     "switch_stage": stage_reached(job.record),
                                     "keep_stage": stage_reached(ep.record)})
        # Take the first candidate, in time, whose switch beats keeping (ties: keep).
        for step, _ in ep.candidates:
            result = ep.results.get(step)
            if result is None:
                return False  # an earlier branch is still out
            if stage_reached(result.record) > stage_reached(ep.record):
                ep.record = result.record
                ep.switches = [*ep.switches, step]
                self._branch(ep, result, queue)
                return self._absorb_done(ep)
        ep.done = True
        return True

    def _absorb_done(self, ep: _Episode) -> bool:
        if ep.candidates:
            return False
        ep.done = True
        return True

    def _branch(self, ep: _Episode, trajectory: _Job, queue: list[_Job]) -> None:
        """`trajectory` is the episode's path now: queue a switch branch per candidate on it."""
        ep.generation += 1
        ep.results = {}
        ep.candidates = [(s, None) for s, _ in trajectory.candidates]
        ep.inputs, trajectory.inputs = trajectory.inputs, {}
        queue[:] = [j for j in queue if j.episode != trajectory.episode]  # stale branches
        for step, state in trajectory.candidates:
            queue.append(_Job(trajectory.episode, state, True, step=step,
                              generation=ep.generation, last_candidate=step))
        trajectory.candidates = []


def evaluate_oracle(env: VecMediatorEnv, plan_many, schedule: Sequence[Reset],
                    progress: Callable[[dict], None] | None = None) -> tuple[list[dict], float]:
    """The oracle's records in schedule order and its wall time (s)."""
    start = time.perf_counter()
    records = OracleSearch(env, plan_many).run(schedule, progress)
    return records, time.perf_counter() - start
