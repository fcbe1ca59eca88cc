"""Skill environments on the rollout engine's worker pool: many envs per process, depth pooled
where it is rendered, and the slice of gymnasium's vector API that the skill Collector uses."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from when2ask_manip.skills.rollout import env_seeds, pool_depth
from when2ask_manip.skills.skill_env import SkillEnv, SkillEnvConfig
from when2ask_manip.worker_pool import SlotFactory, make_pool


class AutoResetSkillEnv:
    """One SkillEnv in a worker slot: pools depth to the policy's input side before it
    crosses the pipe (128² -> 32² is 16 times fewer bytes), and starts the next episode in
    the step that ends one, as gymnasium's same-step autoreset does (reset without a seed,
    so the env's own generator carries on)."""

    def __init__(self, config: SkillEnvConfig, input_size: int) -> None:
        self.env = SkillEnv(config)
        self.input_size = input_size

    def _pooled(self, obs: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        return {**obs, "depth": pool_depth(obs["depth"], self.input_size)}

    def reset(self, seed: int | None) -> dict[str, np.ndarray]:
        obs, _ = self.env.reset(seed=seed)
        return self._pooled(obs)

    def step(self, action: np.ndarray) -> tuple:
        obs, reward, term, trunc, info = self.env.step(action)
        success = bool(info["success"])
        if term or trunc:
            obs, _ = self.env.reset()
        return self._pooled(obs), reward, term, trunc, success

    def expert_action(self) -> np.ndarray:
        return self.env.expert_action()

    def critic_state(self) -> np.ndarray:
        return self.env.critic_state()

    def close(self) -> None:
        self.env.close()


class PoolSkillVecEnv:
    """`num_envs` skill envs in `workers` processes (0: in this process), stepped together.

    Speaks what `Collector` needs of a gymnasium VectorEnv with same-step autoreset:
    `reset(seed=[...])`, `step(actions)` -> (obs, rewards, terminated, truncated, info with
    `final_info["success"]`), `call(name)`, `close()`. Its depth is already at `input_size`."""

    def __init__(self, config: SkillEnvConfig, num_envs: int, input_size: int,
                 workers: int = 2, seed: int | None = None, backend: str = "local",
                 ray_address: str = "", worker_threads: int = 1) -> None:
        if config.depth_size % input_size:
            raise ValueError(f"depth_size={config.depth_size} must be a multiple of "
                             f"input_size={input_size}")
        self.num_envs = num_envs
        self.pool = make_pool(SlotFactory(AutoResetSkillEnv, (config, input_size)), num_envs,
                              workers, threads_per_worker=worker_threads, backend=backend,
                              ray_address=ray_address)
        if seed is not None:
            self.reset(seed=env_seeds(seed, num_envs))

    @staticmethod
    def _stack(items: Sequence[dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
        return {k: np.stack([o[k] for o in items]) for k in items[0]}

    def reset(self, seed: Sequence[int] | None = None) -> tuple[dict[str, np.ndarray], dict]:
        seeds = [None] * self.num_envs if seed is None else list(seed)
        if len(seeds) != self.num_envs:
            raise ValueError(f"{len(seeds)} seeds given for {self.num_envs} envs")
        out = self.pool.call("reset", {k: (s,) for k, s in enumerate(seeds)})
        return self._stack([out[k] for k in range(self.num_envs)]), {}

    def step(self, actions: np.ndarray) -> tuple:
        actions = np.asarray(actions, dtype=np.float32)  # (N, A)
        if actions.shape[0] != self.num_envs:
            raise ValueError(f"actions for {actions.shape[0]} envs; this vector env has "
                             f"{self.num_envs}")
        out = self.pool.call("step", {k: (actions[k],) for k in range(self.num_envs)})
        res = [out[k] for k in range(self.num_envs)]
        obs = self._stack([r[0] for r in res])
        rewards = np.array([r[1] for r in res], np.float64)
        term = np.array([r[2] for r in res], bool)
        trunc = np.array([r[3] for r in res], bool)
        success = np.array([r[4] for r in res], bool)
        done = term | trunc
        info = {"final_info": {"success": success & done, "_success": done},
                "_final_info": done}
        return obs, rewards, term, trunc, info

    def call(self, name: str) -> list:
        return self.pool.call_all(name)

    def close(self) -> None:
        self.pool.close()
