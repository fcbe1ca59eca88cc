"""The rollout engine: N mediator envs of any task in worker processes, the planner (and an
actor's batched skills) here; SB3's VecEnv interface."""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch
from gymnasium import spaces
from stable_baselines3.common.vec_env.base_vec_env import VecEnv

from when2ask_manip.engine import EngineConfig
from when2ask_manip.mediator.engine_lanes import EngineLanes
from when2ask_manip.mediator.lane_slot import LaneTask, Reset
from when2ask_manip.mediator.mdp import PlanFn, check_action
from when2ask_manip.mediator.protocol import TaskMediatorConfig, split_plan_record, starts_option
from when2ask_manip.mediator.protocol import asks as asks_now
from when2ask_manip.worker_pool import WorkerError, make_pool

__all__ = ["Reset", "RolloutEngine"]


@dataclass
class _Track:
    """Main-process bookkeeping of one env's current episode."""

    option: Any = None  # the running option (Pick&Place's Option, a task's name)
    obs: dict | None = None
    info: dict = field(default_factory=dict)
    facts: list[str] = field(default_factory=list)
    reset: Reset | None = None
    index: int = -1  # the episode's position in its schedule
    llm_wall: float = 0.0
    start: float = 0.0
    active: bool = True
    pending: tuple[int, Reset] | None = None  # the next episode, drawn at this one's first step


class RolloutEngine(EngineLanes, VecEnv):
    """N mediator envs of one task (`lanes`: lane_slot.LaneTask) with the stable-baselines3
    VecEnv interface (SB3's PPO trains on it as it is): the same observation, action, reward
    and info as the task's single-env MDP (mdp.AskingMDP), auto-reset at an episode's end
    (info["terminal_observation"], info["episode_record"]).

    The envs step in `engine.workers` processes; the planner (one, in this process) answers
    the asks of all envs in a step together (`plan_many`, if given, in one batch). An `actor`
    (Pick&Place's skills.learned.BatchedActor) computes its options' env actions here, one
    forward per skill per step over the envs running it; a task's own skills act in its
    workers.

    Episodes: `episodes` yields (seed, reset options) for each new episode in turn (default:
    the task's training schedule from `seed`, LaneTask.episodes)."""

    render_mode = None  # SB3 asks; the envs render depth for their policies, no RGB
    task: Any = None  # the MediatorTask its envs run (task_env.TaskVecEnv sets it)

    def __init__(self, planner: PlanFn | None, config: TaskMediatorConfig, lanes: LaneTask,
                 engine: EngineConfig | None = None, seed: int = 0,
                 episodes: Iterator[Reset] | None = None,
                 plan_many: Callable[[list[tuple[list[str], Any]]], list] | None = None,
                 actor: Any = None) -> None:
        self.config, self.lanes = config, lanes
        self.engine = e = engine or EngineConfig()
        self.mode = getattr(config, "mode", "ask")  # a task's MDP always asks (no Never)
        if planner is None and self.mode == "ask":
            raise ValueError("mode 'ask' needs a planner; only mode 'options' runs without one")
        self.planner, self._plan_many, self.actor = planner, plan_many, actor
        # the options whose env actions `actor` computes here (the rest act in the workers)
        self.learned = frozenset(actor.options()) if actor is not None else frozenset()
        torch.set_num_threads(e.torch_threads)
        n_actions = 2 if self.mode == "ask" else len(lanes.options)
        super().__init__(e.num_envs, lanes.observation_space, spaces.Discrete(n_actions))
        self.pool = make_pool(lanes.slot, e.num_envs, e.workers,
                              threads_per_worker=e.worker_threads, backend=e.worker_backend,
                              ray_address=e.ray_address)
        self._episodes = episodes if episodes is not None else self.lanes.episodes(seed)
        self._next_index = 0
        self._tracks = [_Track() for _ in range(e.num_envs)]
        self._actions: np.ndarray | None = None
        self.records: list[dict] = []  # every finished episode, in finishing order
        # Where this process's step time goes (scripts/bench_rollout.py's stage shares): the
        # planner, the learned skills' forward, waiting on the workers (their step and IPC).
        self.timings = {"steps": 0, "step_s": 0.0, "planner_s": 0.0, "forward_s": 0.0,
                        "wait_s": 0.0}

    # ------------------------------------------------------------------------- VecEnv API
    def reset(self) -> dict[str, np.ndarray]:
        obs = self._reset_slots(list(range(self.num_envs)))
        return _stack([obs[k] for k in range(self.num_envs)])

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions)

    def step_wait(self):
        if self._actions is None:
            raise RuntimeError("step_wait() needs step_async(actions) first")
        actions, self._actions = self._actions, None
        t0 = time.perf_counter()
        out = self._step_slots({k: int(actions[k]) for k in range(self.num_envs)})
        self.timings["steps"] += 1
        self.timings["step_s"] += time.perf_counter() - t0
        obs = _stack([out[k][0] for k in range(self.num_envs)])
        rewards = np.array([out[k][1] for k in range(self.num_envs)], np.float32)
        dones = np.array([out[k][2] for k in range(self.num_envs)], bool)
        infos = [out[k][3] for k in range(self.num_envs)]
        return obs, rewards, dones, infos

    def close(self) -> None:
        self.pool.close()

    def get_attr(self, attr_name: str, indices=None) -> list[Any]:
        return [getattr(self, attr_name) for _ in self._indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        raise AttributeError(f"{type(self).__name__} has no per-env attribute {attr_name!r} to set")

    def env_method(self, method_name: str, *args, indices=None, **kwargs) -> list[Any]:
        raise AttributeError(f"{type(self).__name__}'s envs live in workers; no "
                             f"{method_name!r} call")

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        return [False for _ in self._indices(indices)]

    def seed(self, seed: int | None = None) -> list[int | None]:
        self._episodes = self.lanes.episodes(0 if seed is None else seed)
        return [seed] * self.num_envs

    def _indices(self, indices) -> list[int]:
        if indices is None:
            return list(range(self.num_envs))
        return [indices] if isinstance(indices, int) else list(indices)

    # ----------------------------------------------------------------------- evaluation
    def run_episodes(self, policy, episodes: Sequence[Reset],
                     progress: Callable[[dict], None] | None = None,
                     policy_seeds: Sequence[int] | None = None) -> list[dict]:
        """Runs each episode in `episodes` once under an AskingPolicy (whatever num_envs is,
        episode k gets exactly episodes[k], its policy seeded policy_seeds[k], default its
        reset seed); returns the records in episode order."""
        schedule = list(episodes)
        seeds = [r[0] for r in schedule] if policy_seeds is None else list(policy_seeds)
        if len(seeds) != len(schedule):
            raise ValueError(f"{len(seeds)} policy seeds for {len(schedule)} episodes; give "
                             "one per episode")
        self._episodes = iter(schedule)
        self._next_index = 0
        for t in self._tracks:
            t.active = True
        n = min(self.num_envs, len(schedule))
        for k in range(n, self.num_envs):
            self._tracks[k].active = False
        obs = self._reset_slots(list(range(n)))
        records: dict[int, dict] = {}
        for k in range(n):
            policy.reset(seeds[self._tracks[k].index], slot=k)
        while len(records) < len(schedule):
            active = [k for k in range(self.num_envs) if self._tracks[k].active]
            acts = policy.act_batch(_stack([obs[k] for k in active]),
                                    [self._tracks[k].info for k in active], active)
            out = self._step_slots(dict(zip(active, (int(a) for a in acts), strict=True)))
            for k in active:
                o, _, done, info = out[k]
                obs[k] = o
                if done:
                    rec = info["episode_record"]
                    records[rec["index"]] = rec
                    if progress is not None:
                        progress(rec)
                    if self._tracks[k].active:
                        policy.reset(seeds[self._tracks[k].index], slot=k)
        return [records[i] for i in range(len(schedule))]

    # -------------------------------------------------------------------------- internals
    def _next_reset(self) -> tuple[int, Reset] | None:
        try:
            reset = next(self._episodes)
        except StopIteration:
            return None
        index, self._next_index = self._next_index, self._next_index + 1
        return index, reset

    def _reset_slots(self, slots: list[int]) -> dict[int, dict]:
        assigned = {}
        for k in slots:
            nxt = self._next_reset()
            if nxt is None:
                raise ValueError("the episode schedule ran out before every env started")
            assigned[k] = nxt
        out = self._call("reset", {k: (assigned[k][1],) for k in slots}, assigned)
        obs = {}
        for k in slots:
            o, info, facts, actor_obs = out[k]
            self._begin(k, assigned[k], info, facts)
            self._tracks[k].obs = actor_obs
            obs[k] = o
        return obs

    def _begin(self, k: int, assigned: tuple[int, Reset], info: dict, facts: list[str]) -> None:
        t = self._tracks[k]
        t.index, t.reset = assigned
        t.option, t.info, t.facts, t.llm_wall = None, info, facts, 0.0
        t.start = time.perf_counter()
        t.obs, t.pending = None, None

    def _step_slots(self, actions: dict[int, int]) -> dict[int, tuple]:
        """One mediator step of the given envs: {slot: (obs, reward, done, info)}."""
        mode = self.mode
        decisions: dict[int, tuple[bool, Any, dict | None]] = {}
        asks: list[int] = []
        for k, a in actions.items():
            check_action(mode, a, self.lanes.options)
            t = self._tracks[k]
            if mode == "options":
                decisions[k] = (False, self.lanes.options[a], None)
            elif asks_now(self.config, a, t.info):  # the policy's ask, or a forced one
                asks.append(k)
            else:
                decisions[k] = (False, None, None)
        if asks:
            queries = [(self._tracks[k].facts, self._tracks[k].option) for k in asks]
            t0 = time.perf_counter()
            results = (self._plan_many(queries) if self._plan_many is not None
                       else [self.lanes.plan(self.planner, f, o) for f, o in queries])
            self.timings["planner_s"] += time.perf_counter() - t0
            for k, r in zip(asks, results, strict=True):
                plan, cost = split_plan_record(r)
                if cost is not None:
                    self._tracks[k].llm_wall += cost.get("latency_s", 0.0)
                decisions[k] = (True, r.option, plan)
        # Envs whose new option starts after Reset Arm need its observation before the actor
        # can act: one extra round trip for those only.
        nexts = {k: self._peek_reset(k) for k in actions}
        staged: dict[int, tuple] = {}
        obs_for: dict[int, dict] = {}
        switching = [k for k in actions if self._switches(k, decisions[k][1])]
        two_phase = [k for k in switching if self._tracks[k].option is not None
                     and decisions[k][1] in self.learned]
        if two_phase:
            t0 = time.perf_counter()
            first = self._call("decide", {k: (*decisions[k], nexts[k]) for k in two_phase})
            self.timings["wait_s"] += time.perf_counter() - t0
            for k, (kind, payload) in first.items():
                if kind == "done":
                    staged[k] = payload
                else:
                    obs_for[k] = payload
        running = {}
        for k in actions:
            if k in staged:
                continue
            t = self._tracks[k]
            option = decisions[k][1] if self._switches(k, decisions[k][1]) else t.option
            if self.actor is not None and option in self.learned:
                if self._switches(k, decisions[k][1]):  # a new option, or one restarted
                    self.actor.start(k, option)
                running[k] = (option, obs_for.get(k) or self._actor_obs(k))
        # In lane groups: while the workers step one group, this process computes the next
        # group's skill actions (engine.groups; one group: one forward, then every step).
        tickets = []
        for group in self._lane_groups([k for k in actions if k not in staged]):
            mine = {k: running[k] for k in group if k in running}
            t0 = time.perf_counter()
            acts = self.actor.act(mine) if mine else {}
            self.timings["forward_s"] += time.perf_counter() - t0
            calls = {k: ("act", (acts.get(k), nexts[k])) if k in obs_for else
                     ("step", (*decisions[k], acts.get(k), nexts[k])) for k in group}
            for method in ("act", "step"):
                part = {k: args for k, (m, args) in calls.items() if m == method}
                if part:
                    tickets.append(self._submit(method, part))
        results: dict[int, tuple] = dict(staged)
        t0 = time.perf_counter()
        for ticket in tickets:
            results.update(self._collect(ticket))
        self.timings["wait_s"] += time.perf_counter() - t0
        return {k: self._absorb(k, results[k], nexts[k]) for k in actions}

    def _lane_groups(self, lanes: list[int]) -> list[list[int]]:
        """`lanes` in engine.groups groups, each worker's lanes dealt evenly over them (so
        that every worker has work in every group); empty groups left out."""
        n = self.engine.groups
        if n == 1:
            return [lanes] if lanes else []
        by_worker: dict[int, list[int]] = {}
        for k in lanes:
            by_worker.setdefault(self.pool.owner(k), []).append(k)
        groups: list[list[int]] = [[] for _ in range(n)]
        for mine in by_worker.values():
            for i, k in enumerate(mine):
                groups[i * n // len(mine)].append(k)
        return [g for g in groups if g]

    def _submit(self, method: str, args: dict[int, tuple]):
        return self._named(lambda: self.pool.submit(method, args), method)

    def _collect(self, ticket) -> dict[int, Any]:
        return self._named(lambda: self.pool.collect(ticket), ticket.method)

    def _named(self, run: Callable[[], Any], method: str, starting: dict | None = None):
        """run(), with a worker's failure named by env index and the seed of its episode
        (the pool has shut down by then: nothing waits on the broken worker)."""
        try:
            return run()
        except WorkerError as err:
            k = err.slot
            reset = (starting or {}).get(k, (None, self._tracks[k].reset))[1]
            seed = None if reset is None else reset[0]
            raise WorkerError(k, f"env {k} (episode seed {seed}) failed in {method}: "
                                 f"{err}") from err

    def _call(self, method: str, args: dict[int, tuple], starting: dict | None = None
              ) -> dict[int, Any]:
        """pool.call, with a failure named by env index and the seed of its episode."""
        return self._named(lambda: self.pool.call(method, args), method, starting)

    def _switches(self, k: int, planned: Any) -> bool:
        t = self._tracks[k]
        return starts_option(planned, t.option, bool(t.info.get("option_done")),
                             restart_ended=self.lanes.restart_ended)

    def _peek_reset(self, k: int) -> Reset | None:
        """The next episode's reset for env k, drawn now (used only if this step ends it)."""
        t = self._tracks[k]
        if t.pending is None:
            t.pending = self._next_reset()
        return None if t.pending is None else t.pending[1]

    def _actor_obs(self, k: int) -> dict[str, np.ndarray]:
        o = self._tracks[k].obs
        if o is None:
            raise RuntimeError(f"env {k} has no observation yet")
        return o

    def _absorb(self, k: int, result: tuple, next_reset: Reset | None) -> tuple:
        obs, reward, terminated, truncated, info, facts, actor_obs, record, reset = result
        t = self._tracks[k]
        t.option = None if info["option"] is None else self.lanes.parse_option(info["option"])
        t.info, t.facts = info, facts
        t.obs = actor_obs
        done = bool(terminated or truncated)
        if not done:
            return obs, reward, False, info
        info = dict(info)
        info["TimeLimit.truncated"] = bool(truncated and not terminated)
        info["terminal_observation"] = obs
        info["episode_record"] = {"index": t.index, **record, "llm_wall_s": t.llm_wall,
                                  "wall_s": time.perf_counter() - t.start}
        pending, t.pending = t.pending, None
        self.records.append(info["episode_record"])
        if reset is None:
            t.active = False
            return obs, reward, True, info
        r_obs, r_info, r_facts, r_actor = reset
        self._begin(k, pending, r_info, r_facts)
        t.obs = r_actor
        return r_obs, reward, True, info


def _stack(observations: list[dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
    return {key: np.stack([o[key] for o in observations]) for key in observations[0]}
