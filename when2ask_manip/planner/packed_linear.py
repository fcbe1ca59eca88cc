"""Inference-only linear layers with oneDNN-prepacked bf16 weights, for the CPU planner."""

from __future__ import annotations

import torch


class PackedLinear(torch.nn.Module):
    """A frozen `nn.Linear` whose weight oneDNN has reordered once into its blocked layout.

    A plain bf16 `F.linear` on the CPU repacks the weight on every call, which costs about as
    much as the product itself for the planner's short sequences (tens of tokens); packing
    once makes a query 11–16 % faster (bench_planner.py), with bit-identical results."""

    def __init__(self, linear: torch.nn.Linear) -> None:
        super().__init__()
        self.in_features, self.out_features = linear.in_features, linear.out_features
        self.weight = torch.ops.mkldnn._reorder_linear_weight(linear.weight.detach(), None)
        self.bias = None if linear.bias is None else linear.bias.detach()

    def forward(self, x: torch.Tensor) -> torch.Tensor:  # (..., in) -> (..., out)
        return torch.ops.mkldnn._linear_pointwise(x, self.weight, self.bias, "none", [], "")


def can_pack(model: torch.nn.Module) -> bool:
    """Whether `pack_linears` applies: bf16 weights on the CPU with oneDNN bf16 support."""
    try:
        param = next(model.parameters())
    except StopIteration:
        return False
    return (param.dtype == torch.bfloat16 and param.device.type == "cpu"
            and torch.backends.mkldnn.is_available()
            and bool(torch.ops.mkldnn._is_mkldnn_bf16_supported()))


def pack_linears(module: torch.nn.Module) -> int:
    """Replaces every `nn.Linear` below `module` by a PackedLinear (in place, for inference
    only: packed weights take no gradient). Returns how many were replaced."""
    count = 0
    for name, child in module.named_children():
        if isinstance(child, torch.nn.Linear):
            setattr(module, name, PackedLinear(child))
            count += 1
        else:
            count += pack_linears(child)
    return count
