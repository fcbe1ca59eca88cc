"""The learned skills' batched forward (the rollout engine's main-process step), today's against
faster variants in one run: inference mode, channels-last, bf16 autocast, torch.compile (and
ONNX Runtime where installed). Each variant is timed in interleaved rounds against today's on
the same recorded observations and recurrent states, and its actions are compared with
today's (max abs difference).

    python scripts/bench_forward.py --json docs/records/forward_bench.json
"""

from __future__ import annotations

import argparse
import contextlib
import copy
import json
import platform
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from when2ask_manip.atomic import write_json_atomic
from when2ask_manip.config_args import add_config_args, setting
from when2ask_manip.env import PickPlaceEnv
from when2ask_manip.options import Option
from when2ask_manip.skills.actor import shipped_skill_checkpoint
from when2ask_manip.skills.checkpoint import load_skill_policy
from when2ask_manip.skills.learned import SkillStepper
from when2ask_manip.skills.onnx_forward import (
    INSTALL_HINT,
    onnxruntime_available,
    onnxruntime_policy,
)

SKILL_OPTION = {"navigate": Option.NAVIGATE_TABLE, "pick": Option.PICK, "place": Option.PLACE}
TOLERANCE = 1e-3  # max |action difference| a variant may have against today's to be kept


def recorded_obs(batch: int, size: int) -> tuple[np.ndarray, np.ndarray]:
    """(B, S, S, 1) depth and (B, 24) sensors from the start of `batch` training specs."""
    env = PickPlaceEnv(split="train", depth_size=size)
    depth, sensors = [], []
    for k in range(batch):
        obs, _ = env.reset(seed=k, options={"spec_index": k})
        depth.append(obs["depth"])
        sensors.append(obs["sensors"])
    env.close()
    return np.stack(depth), np.stack(sensors)


class Bf16Policy(torch.nn.Module):
    """A skill policy whose forward runs under CPU bf16 autocast, its outputs back in fp32."""

    def __init__(self, policy) -> None:
        super().__init__()
        self.inner = policy
        self.kwargs, self.action_dim = policy.kwargs, policy.action_dim
        self.initial_state, self.distribution = policy.initial_state, policy.distribution

    def forward(self, obs, prev_action, starts, state):
        with torch.autocast("cpu", dtype=torch.bfloat16):
            mean, value, (h, c) = self.inner(obs, prev_action, starts, state)
        return mean.float(), value.float(), (h.float(), c.float())


def variant_steppers(policy, skill: str, batch: int) -> dict[str, tuple[SkillStepper, object]]:
    """name -> (stepper, context manager factory) for each variant that builds here."""
    out = {"today": (SkillStepper(policy, skill, batch), contextlib.nullcontext)}
    out["inference_mode"] = (SkillStepper(policy, skill, batch), torch.inference_mode)
    cl = copy.deepcopy(policy).to(memory_format=torch.channels_last)
    out["channels_last"] = (SkillStepper(cl, skill, batch), contextlib.nullcontext)
    out["bf16_autocast"] = (SkillStepper(Bf16Policy(policy), skill, batch),
                            contextlib.nullcontext)
    if onnxruntime_available():  # engine.skill_forward "onnxruntime"
        out["onnxruntime_resnet"] = (SkillStepper(onnxruntime_policy(policy), skill, batch),
                                     contextlib.nullcontext)
    else:
        print(f"onnxruntime unavailable: {INSTALL_HINT}")
    try:
        compiled = copy.deepcopy(policy)
        compiled.features = torch.compile(compiled.features, dynamic=False)
        out["compile_features"] = (SkillStepper(compiled, skill, batch), contextlib.nullcontext)
    except Exception as err:  # noqa: BLE001 - a machine without a compiler: reported, skipped
        print(f"torch.compile unavailable: {err}")
    return out


@dataclass(frozen=True)
class BenchForwardArgs:
    """The benchmark's settings (its flags)."""

    skill: str = setting("navigate", choices=("navigate", "pick", "place"))  # the shipped skill
    batch: int = setting(16, low=1)  # envs in one forward (the engine's)
    rounds: int = setting(20, low=1)  # interleaved timing rounds
    steps: int = setting(20, low=1)  # forwards per variant per round
    torch_threads: int = setting(2, low=1)  # torch threads
    json: Path | None = None  # also write the figures' JSON here


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    add_config_args(p, BenchForwardArgs, check_bounds=True, types={"json": Path})
    a = p.parse_args()
    torch.set_num_threads(a.torch_threads)
    policy, payload = load_skill_policy(shipped_skill_checkpoint(a.skill))
    size = int(policy.kwargs["input_size"])
    depth, sensors = recorded_obs(a.batch, size * 2)
    option = SKILL_OPTION[a.skill]
    options = [option] * a.batch
    slots = list(range(a.batch))
    steppers = variant_steppers(policy, a.skill, a.batch)
    reference = None
    agreement, failed = {}, {}
    for name, (stepper, ctx) in list(steppers.items()):  # warm-up (compiles) and agreement
        try:
            with ctx():
                acts = [stepper.act(slots, depth, sensors, options) for _ in range(3)]
        except Exception as err:  # noqa: BLE001 - reported, dropped
            failed[name] = f"{type(err).__name__}: {err}"
            del steppers[name]
            continue
        acts = np.stack(acts)
        reference = acts if reference is None else reference
        agreement[name] = float(np.abs(acts - reference).max())
    times = {name: [] for name in steppers}
    for _ in range(a.rounds):
        for name, (stepper, ctx) in steppers.items():
            stepper.reset(slots)
            with ctx():
                start = time.perf_counter()
                for _ in range(a.steps):
                    stepper.act(slots, depth, sensors, options)
                times[name].append((time.perf_counter() - start) / a.steps)
    today = float(np.median(times["today"]))
    rows = {name: {"ms_per_forward": 1e3 * float(np.median(t)),
                   "speedup_vs_today": today / float(np.median(t)),
                   "max_abs_action_diff": agreement[name],
                   "within_tolerance": agreement[name] <= TOLERANCE}
            for name, t in times.items()}
    report = {"skill": a.skill, "batch": a.batch, "input_size": size,
              "torch_threads": a.torch_threads, "torch": torch.__version__,
              "machine": platform.processor() or platform.machine(),
              "cpu_capability": torch.backends.cpu.get_cpu_capability(),
              "tolerance": TOLERANCE, "variants": rows, "failed": failed}
    print(json.dumps(report, indent=1))
    if a.json:
        write_json_atomic(a.json, report)


if __name__ == "__main__":
    main()
