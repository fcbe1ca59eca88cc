"""A new task is one SkillTask subclass (a MediatorTask of skills over a gym env): a toy corridor
runs through the mediator MDP, the one evaluator and gymnasium's checker with nothing else added
(DEVELOPERS.md "Adding a task")."""

from __future__ import annotations

from dataclasses import dataclass

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.utils.env_checker import check_env

from when2ask_manip.engine import EngineConfig
from when2ask_manip.mediator.baselines import AlwaysMediator, HardCodedMediator, RandomMediator
from when2ask_manip.mediator.evaluate import evaluate
from when2ask_manip.mediator.protocol import TaskMediatorConfig
from when2ask_manip.mediator.task_env import SkillTask, TaskMediatorEnv, TaskVecEnv

LENGTH = 6  # cells from the start to the door


class CorridorEnv(gym.Env):
    """Walk right to the door (action 1), then open it (action 2): reward 1, the episode ends."""

    observation_space = spaces.Box(0, 1, (1, 1, LENGTH + 1), np.float32)
    action_space = spaces.Discrete(3)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.x = int(self.np_random.integers(0, 3))
        return self._obs(), {}

    def step(self, action):
        if action == 1:
            self.x = min(self.x + 1, LENGTH)
        opened = action == 2 and self.x == LENGTH
        return self._obs(), float(opened), opened, False, {"success": opened}

    def _obs(self):
        out = np.zeros((1, 1, LENGTH + 1), np.float32)
        out[0, 0, self.x] = 1.0
        return out


@dataclass
class Walk:
    time_limit: int = 20

    def start(self, env): pass
    def act(self, env): return 1
    def done(self, env): return env.x == LENGTH


@dataclass
class OpenDoor:
    time_limit: int = 3

    def start(self, env): pass
    def act(self, env): return 2
    def done(self, env): return False


@dataclass
class CorridorTask(SkillTask):
    name: str = "corridor"
    options: tuple[str, ...] = ("walk", "open door")
    frame_shape: tuple[int, ...] = (1, 1, LENGTH + 1)
    test_seeds: tuple[int, ...] = tuple(range(1000, 1010))
    train_seeds: range = range(1000)

    def make_env(self): return CorridorEnv()
    def frame(self, env, obs): return obs
    def facts(self, env): return ["at the door"] if env.x == LENGTH else ["door not reached"]
    def make_skill(self, option): return Walk() if option == "walk" else OpenDoor()


@dataclass
class Answer:
    option: str

    def to_dict(self) -> dict:
        return {"option": self.option, "latency_s": 0.001}


def planner(facts, current, options):
    return Answer("open door" if facts == ["at the door"] else "walk")


def test_a_new_task_runs_through_the_mdp_and_the_evaluator():
    env = TaskMediatorEnv(CorridorTask(), planner, TaskMediatorConfig(penalty=0.05))
    check_env(env, skip_render_check=True)
    hard = evaluate(env, HardCodedMediator(), episodes=4, progress=False)
    assert hard["task"] == "corridor" and hard["summary"]["success"]["mean"] == 1.0
    # Hard-coded asks twice (the forced first ask, then at Walk's end) in every episode
    assert [e["interactions"] for e in hard["episodes"]] == [2] * 4
    assert hard["summary"]["llm_wall_s"]["mean"] == 0.002  # the planner's cost is counted
    always = evaluate(env, AlwaysMediator(), episodes=4, progress=False)
    assert always["summary"]["success"]["mean"] == 1.0
    assert all(a["interactions"] > 2 for a in always["episodes"])
    # episode k is the task's test seed k, whatever the method
    assert [e["seed"] for e in always["episodes"]] == [1000, 1001, 1002, 1003]


def test_an_option_past_its_time_limit_ends_the_episode():
    def stubborn(facts, current, options):  # never opens the door
        return Answer("walk")

    env = TaskMediatorEnv(CorridorTask(), stubborn, TaskMediatorConfig())
    report = evaluate(env, HardCodedMediator(), episodes=2, progress=False)
    assert report["summary"]["success"]["mean"] == 0.0
    assert {e["end"] for e in report["episodes"]} == {"timeout walk"}


def test_ask_cost_charges_every_ask_and_eq1_the_repeats():
    """The reward's two terms (mediator/protocol.py: ask_penalty): ask_cost on every ask,
    eq. 1's penalty on top where the answer repeats the running option."""
    env = TaskMediatorEnv(CorridorTask(), planner, TaskMediatorConfig(penalty=0.25,
                                                                      ask_cost=0.5))
    env.reset(seed=1000)
    _, reward, *_ = env.step(0)  # the forced first ask: "walk", a new option
    assert reward == -0.5
    _, reward, *_ = env.step(1)  # asked again while walking: the same answer
    assert reward == -0.75
    _, reward, *_ = env.step(0)  # no ask, no cost
    assert reward == 0.0


def _outcomes(report: dict) -> list[dict]:
    return [{k: e[k] for k in ("seed", "success", "interactions", "steps", "end", "options")}
            for e in report["episodes"]]


def test_the_new_task_runs_on_the_rollout_engine_as_in_its_own_env():
    """The same task on the engine (3 envs for 7 episodes: envs start and end episodes out of
    step): every method's records are the single env's, Random's draws included (episode k's
    policy seeded seed + k either way)."""
    config = TaskMediatorConfig(penalty=0.05)
    single = TaskMediatorEnv(CorridorTask(), planner, config)
    engine = TaskVecEnv(CorridorTask(), planner, config,
                        engine=EngineConfig(num_envs=3, workers=0, torch_threads=1))
    try:
        for policy in (HardCodedMediator(), AlwaysMediator(), RandomMediator(0.5, seed=0)):
            ran = evaluate(engine, policy, episodes=7, seed=3, progress=False)
            assert ran["engine"]["num_envs"] == 3
            assert _outcomes(ran) == _outcomes(evaluate(single, policy, episodes=7, seed=3,
                                                        progress=False)), policy.name
    finally:
        engine.close()


def test_the_engine_trains_on_the_tasks_training_seeds_in_turn():
    """SB3's VecEnv interface; training episode k (auto-reset) is on training seed
    (seed + k) mod their number, never a test seed."""
    task = CorridorTask(train_seeds=range(5))
    venv = TaskVecEnv(task, planner, TaskMediatorConfig(), seed=3,
                      engine=EngineConfig(num_envs=2, workers=0, torch_threads=1))
    try:
        venv.reset()
        records = []
        while len(records) < 6:
            _, _, dones, infos = venv.step(np.ones(2, np.int64))
            records += [i["episode_record"] for i, d in zip(infos, dones, strict=True) if d]
        assert venv.observation_space == TaskMediatorEnv(task, planner).observation_space
        assert all(r["seed"] == (3 + r["index"]) % 5 for r in records), records
        assert len({r["index"] for r in records}) == len(records)
    finally:
        venv.close()


def test_validation_holds_out_the_tasks_last_training_seeds():
    from when2ask_manip.mediator.validation import held_in, task_validation_schedule

    task = CorridorTask()
    assert held_in(task).train_seeds == range(900) and task.train_seeds == range(1000)
    schedule = task_validation_schedule(task, 102)
    assert [s for s, _ in schedule[:2]] == [900, 901] and schedule[100][0] == 900
    assert not set(s for s, _ in schedule) & set(task.test_seeds)
