"""The learned skills' ResNet forward on ONNX Runtime (EngineConfig.skill_forward "onnxruntime")."""

from __future__ import annotations

import copy
import io
import warnings

import numpy as np
import torch
from torch import nn

from when2ask_manip.skills.learned import ComposedSkillPolicy
from when2ask_manip.skills.policy import DepthResNet, SkillPolicy

INSTALL_HINT = "pip install -e '.[onnx]' (onnxruntime and onnx)"
# Where ONNX Runtime's features may differ from torch's (fp32, other kernel order): measured
# ~3e-6 on the shipped skills; tests/skills/test_onnx_forward.py holds the actions to 1e-4.
TOLERANCE = 1e-4


def onnxruntime_available() -> bool:
    """Whether this machine can run skill_forward "onnxruntime" (both packages import)."""
    try:
        import onnx  # noqa: F401 - torch.onnx.export needs it
        import onnxruntime  # noqa: F401
    except ImportError:
        return False
    return True


class OrtDepthResNet(nn.Module):
    """A DepthResNet's forward as one ONNX Runtime session (fused kernels, far fewer op
    dispatches than torch's eager GroupNorm and small convolutions on a CPU): depth
    (B, 1, S, S), S the network's input side -> features (B, out_dim), as the torch module."""

    def __init__(self, resnet: DepthResNet, threads: int = 1) -> None:
        super().__init__()
        try:
            import onnxruntime as ort
        except ImportError as err:
            raise ImportError(f"skill_forward='onnxruntime' needs onnxruntime: {INSTALL_HINT}"
                              ) from err
        self.input_size, self.out_dim = resnet.input_size, resnet.out_dim
        buffer = io.BytesIO()
        example = torch.zeros(2, 1, self.input_size, self.input_size)
        try:
            with warnings.catch_warnings():
                # The trace fixes two shape checks as constants (the input side, which forward
                # pools to, and GroupNorm's values-per-group test): neither depends on the batch.
                warnings.simplefilter("ignore", torch.jit.TracerWarning)
                torch.onnx.export(copy.deepcopy(resnet).eval(), (example,), buffer,
                                  dynamo=False, input_names=["depth"],
                                  output_names=["features"],
                                  dynamic_axes={"depth": {0: "batch"}, "features": {0: "batch"}})
        except Exception as err:  # torch raises its own error type when onnx is missing
            raise ImportError(f"skill_forward='onnxruntime' could not export the skill "
                              f"network ({type(err).__name__}: {err}); {INSTALL_HINT}") from err
        options = ort.SessionOptions()
        # One thread: beside torch's own pool (the LSTM and heads) a second multi-threaded pool
        # contends for the cores; on 2 quiet cores 2 ORT threads made the whole forward 1.4-2x
        # slower than 1 (docs/rollout_engine.md, 2026-12-24).
        options.intra_op_num_threads = threads
        options.inter_op_num_threads = 1
        options.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
        self.session = ort.InferenceSession(buffer.getvalue(), options,
                                            providers=["CPUExecutionProvider"])

    def forward(self, depth: torch.Tensor) -> torch.Tensor:
        if depth.shape[-1] != self.input_size:  # as DepthResNet: pool to the network's input
            depth = torch.nn.functional.adaptive_avg_pool2d(depth, self.input_size)
        x = np.ascontiguousarray(depth.detach().numpy(), dtype=np.float32)
        return torch.from_numpy(self.session.run(None, {"depth": x})[0])


def onnxruntime_policy(policy: SkillPolicy | ComposedSkillPolicy, threads: int = 1
                       ) -> SkillPolicy | ComposedSkillPolicy:
    """A copy of `policy` whose depth ResNet runs on ONNX Runtime (the sensor MLP, LSTM and
    heads stay torch: a small share of the forward); `policy` itself is left as it is."""
    if isinstance(policy, ComposedSkillPolicy):
        return ComposedSkillPolicy(onnxruntime_policy(policy.drive, threads),
                                   onnxruntime_policy(policy.arm, threads), policy.skill)
    out = copy.deepcopy(policy)
    out.features.resnet = OrtDepthResNet(policy.features.resnet, threads)
    return out.eval()
