"""Benchmarks the skill policy: inference ms/step, training samples/s, collection steps/s."""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
import torchvision

from when2ask_manip.atomic import write_json_atomic
from when2ask_manip.config_args import add_config_args, setting
from when2ask_manip.skills.checkpoint import build_policy
from when2ask_manip.skills.pool_vec_env import PoolSkillVecEnv
from when2ask_manip.skills.ppo import bc_updates
from when2ask_manip.skills.rollout import Collector, make_vec_env
from when2ask_manip.skills.skill_env import SkillEnvConfig


def _best(fn, repeats: int) -> float:
    """Best-of-n wall time (s): the least disturbed run on a shared machine."""
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times)


def bench_skill(threads: int = 1, repeats: int = 5, train_updates: int = 5,
                rollout_steps: int = 256) -> dict:
    """Per-step inference of one policy (batch 1, recurrent), BC training samples/s (8
    sequences of 64 steps), and collection steps/s (4 subprocess envs, depth 128)."""
    torch.set_num_threads(threads)
    policy = build_policy("pick").eval()
    size = policy.kwargs["input_size"]
    obs = {"depth": torch.rand(1, 1, size, size, 1), "sensors": torch.rand(1, 1, 24),
           "option": torch.zeros(1, 1, 4)}
    state = policy.initial_state(1)
    prev, start = torch.zeros(1, 1, 8), torch.zeros(1, 1, dtype=torch.bool)

    @torch.no_grad()
    def infer() -> None:
        for _ in range(50):
            policy(obs, prev, start, state)

    ref_net = torchvision.models.resnet18(num_classes=8).eval()
    ref_x = torch.rand(1, 3, size, size)

    @torch.no_grad()
    def infer_ref() -> None:
        for _ in range(50):
            ref_net(ref_x)

    infer(), infer_ref()
    ms = 1000 * _best(infer, repeats) / 50
    ms_ref = 1000 * _best(infer_ref, repeats) / 50

    T, B = 64, 8
    rng = np.random.default_rng(0)
    data = {"depth": rng.random((T, 4 * B, size, size, 1)).astype(np.float16),
            "sensors": rng.standard_normal((T, 4 * B, 24)).astype(np.float32),
            "option": np.zeros((T, 4 * B, 4), np.float32),
            "prev_actions": np.zeros((T, 4 * B, 8), np.float32),
            "starts": rng.random((T, 4 * B)) < 0.012,
            "expert": rng.uniform(-1, 1, (T, 4 * B, 8)).astype(np.float32),
            "h0": np.zeros((2, 4 * B, 512), np.float32), "c0": np.zeros((2, 4 * B, 512),
                                                                       np.float32)}
    policy.train()
    opt = torch.optim.Adam(policy.parameters(), lr=1e-4)

    def train() -> None:
        bc_updates(policy, opt, data, np.zeros((T, 4 * B), np.float32), train_updates, B, rng)

    ref_opt = torch.optim.Adam(ref_net.parameters(), lr=1e-4)
    ref_batch = torch.rand(T * B, 3, size, size)
    ref_net.train()

    def train_ref() -> None:
        for _ in range(train_updates):
            loss = ref_net(ref_batch).pow(2).mean()
            ref_opt.zero_grad()
            loss.backward()
            ref_opt.step()

    train(), train_ref()
    samples = T * B * train_updates
    train_sps = samples / _best(train, max(2, repeats // 2))
    train_sps_ref = samples / _best(train_ref, max(2, repeats // 2))

    vec = make_vec_env(SkillEnvConfig(skill="pick", depth_size=128), 4, seed=0)
    collector = Collector(vec, policy.eval())
    collector.collect(16, deterministic=True)
    t = time.perf_counter()
    collector.collect(rollout_steps // 4, deterministic=True)
    collect_sps = rollout_steps / (time.perf_counter() - t)
    vec.close()
    return {"threads": threads, "input_size": size,
            "policy_ms_per_step": ms, "resnet18_full_ms_per_frame": ms_ref,
            "inference_speedup_vs_resnet18": ms_ref / ms,
            "train_samples_per_s": train_sps, "resnet18_full_train_samples_per_s": train_sps_ref,
            "train_speedup_vs_resnet18": train_sps / train_sps_ref,
            "collect_env_steps_per_s": collect_sps}


def bench_collect(skill: str = "pick", depth_size: int = 128, steps: int = 512,
                  pool_envs: tuple[int, ...] = (8, 16), workers: int = 2,
                  threads: int = 1, labels: bool = False) -> dict:
    """Collection in env steps/s: gymnasium's AsyncVectorEnv with 4 envs (the path
    train-skill used) against the engine's worker pool with N envs in `workers` processes, in
    the same run; `steps` env steps per case after a warm-up. Sampled actions (PPO); with
    `labels` the expert labels every step as well (DAgger)."""
    torch.set_num_threads(threads)
    policy = build_policy(skill).eval()
    size = policy.kwargs["input_size"]
    cfg = SkillEnvConfig(skill=skill, depth_size=depth_size)
    cases = [("gym_async_4", lambda: make_vec_env(cfg, 4, seed=0))]
    cases += [(f"pool_{n}", lambda n=n: PoolSkillVecEnv(cfg, n, size, workers, seed=0))
              for n in pool_envs]
    out: dict = {"skill": skill, "depth_size": depth_size, "input_size": size,
                 "workers": workers, "threads": threads, "labels": labels, "cases": {}}
    for name, make in cases:
        vec = make()
        collector = Collector(vec, policy)
        collector.collect(8, want_labels=labels)
        per_env = max(1, steps // vec.num_envs)
        t = time.perf_counter()
        collector.collect(per_env, want_labels=labels)
        sps = per_env * vec.num_envs / (time.perf_counter() - t)
        vec.close()
        out["cases"][name] = {"env_steps_per_s": sps}
    ref = out["cases"]["gym_async_4"]["env_steps_per_s"]
    for case in out["cases"].values():
        case["ratio_vs_gym_async_4"] = case["env_steps_per_s"] / ref
    return out


@dataclass(frozen=True)
class BenchSkillArgs:
    """The benchmark's settings (its flags)."""

    threads: int = setting(1, low=1)  # torch threads
    out: Path = Path("results/bench_skill.json")  # the figures' JSON


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    add_config_args(parser, BenchSkillArgs, check_bounds=True, types={"out": Path})
    args = parser.parse_args()
    result = bench_skill(threads=args.threads)
    write_json_atomic(args.out, result)
    print(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
