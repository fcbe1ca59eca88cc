"""The learned skills' ResNet on ONNX Runtime (EngineConfig.skill_forward "onnxruntime"): the
same actions as torch's forward to a tolerance, and a clear error where the packages are
missing (the same episodes through the engine: tests/mediator/tasks/pickplace/test_vec_env.py)."""

from __future__ import annotations

import builtins

import numpy as np
import pytest

from when2ask_manip.env import PickPlaceEnv
from when2ask_manip.options import Option
from when2ask_manip.skills.actor import shipped_skill_checkpoint
from when2ask_manip.skills.checkpoint import load_skill_policy
from when2ask_manip.skills.learned import make_stepper
from when2ask_manip.skills.onnx_forward import TOLERANCE, onnxruntime_available

needs_ort = pytest.mark.skipif(not onnxruntime_available(),
                               reason="onnxruntime not installed (pip install -e '.[onnx]')")
OPTION = {"navigate": Option.NAVIGATE_TABLE, "pick": Option.PICK, "place": Option.PLACE}


def _starts(n: int, size: int) -> tuple[np.ndarray, np.ndarray]:
    """(n, S, S, 1) depth and (n, 24) sensors at n test-spec starts."""
    env = PickPlaceEnv(split="test", depth_size=size)
    obs = [env.reset(seed=k, options={"spec_index": k})[0] for k in range(n)]
    env.close()
    return np.stack([o["depth"] for o in obs]), np.stack([o["sensors"] for o in obs])


@needs_ort
@pytest.mark.parametrize("skill", ["navigate", "pick", "place"])
def test_the_onnxruntime_forward_acts_as_torchs(skill):
    from when2ask_manip.skills.onnx_forward import onnxruntime_policy

    policy, _ = load_skill_policy(shipped_skill_checkpoint(skill))
    ort_policy = onnxruntime_policy(policy)
    assert ort_policy.features.resnet is not policy.features.resnet  # the original is kept
    depth, sensors = _starts(6, 2 * int(policy.kwargs["input_size"]))
    torch_steps, ort_steps = make_stepper(policy, skill, 6), make_stepper(ort_policy, skill, 6)
    slots, options = list(range(6)), [OPTION[skill]] * 6
    for _ in range(4):  # recurrent steps: the states stay together too
        a = torch_steps.act(slots, depth, sensors, options)
        b = ort_steps.act(slots, depth, sensors, options)
        assert np.abs(a - b).max() <= TOLERANCE
    # a batch of another size than the export's example, and one slot
    assert np.abs(torch_steps.act([3], depth[3:4], sensors[3:4], options[:1])
                  - ort_steps.act([3], depth[3:4], sensors[3:4], options[:1])).max() <= TOLERANCE


def test_a_missing_onnxruntime_is_named_with_the_install_command(monkeypatch):
    from when2ask_manip.skills.onnx_forward import OrtDepthResNet

    real_import = builtins.__import__

    def no_ort(name, *args, **kwargs):
        if name == "onnxruntime":
            raise ImportError("No module named 'onnxruntime'")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_ort)
    policy, _ = load_skill_policy(shipped_skill_checkpoint("navigate"))
    with pytest.raises(ImportError, match=r"skill_forward='onnxruntime' needs onnxruntime: "
                                          r"pip install -e '\.\[onnx\]'"):
        OrtDepthResNet(policy.features.resnet)


def test_the_engine_refuses_an_unknown_forward():
    from when2ask_manip.engine import EngineConfig

    with pytest.raises(ValueError, match=r"skill_forward='jax' is not allowed; use one of "
                                         r"\('torch', 'onnxruntime'\)"):
        EngineConfig(skill_forward="jax")


@needs_ort
def test_eval_skill_scores_the_same_episodes_on_either_forward():
    from when2ask_manip.skills.evaluate import evaluate_skill

    path = shipped_skill_checkpoint("navigate")
    ort = evaluate_skill("navigate", path, 2, num_envs=2, workers=0, skill_forward="onnxruntime")
    ref = evaluate_skill("navigate", path, 2, num_envs=2, workers=0)
    # the same outcomes; the returns may differ in the third decimal (actions within 1e-6)
    outcome = lambda r: [(e["seed"], e["success"], e["steps"]) for e in r["episodes"]]  # noqa: E731
    assert outcome(ort) == outcome(ref) and ort["engine"]["skill_forward"] == "onnxruntime"
    assert all(abs(a["return"] - b["return"]) < 0.01
               for a, b in zip(ort["episodes"], ref["episodes"], strict=True))
    with pytest.raises(ValueError, match=r"skill_forward='jax' is not allowed"):
        evaluate_skill("navigate", path, 1, skill_forward="jax")
