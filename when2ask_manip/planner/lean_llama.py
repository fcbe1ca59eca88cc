"""A lean inference forward pass for Llama-architecture models (the bundled SmolLM2) on the CPU."""

from __future__ import annotations

import torch
import torch.nn.functional as F

# (keys, values) of one layer: (1, kv_heads, positions, head_dim) each.
LayerKV = tuple[torch.Tensor, torch.Tensor]


def supports(model: torch.nn.Module) -> bool:
    """Whether `LeanLlama` reproduces `model`'s forward: a transformers LlamaForCausalLM with
    plain RoPE, no biases and a bias-free MLP (SmolLM2, Llama-2/3 style models, Vicuna)."""
    cfg = getattr(model, "config", None)
    if cfg is None or getattr(cfg, "model_type", None) != "llama":
        return False
    rope = getattr(cfg, "rope_parameters", None) or {"rope_type": "default"}
    return (rope.get("rope_type", "default") == "default" and not cfg.attention_bias
            and not cfg.mlp_bias and getattr(cfg, "pretraining_tp", 1) == 1
            and cfg.hidden_act == "silu" and hasattr(model, "model")
            and getattr(model.model.rotary_emb, "attention_scaling", 1.0) == 1.0)


class LeanLlama:
    """The same arithmetic as transformers' Llama forward (bit-identical logits on the bundled
    model) without its per-call bookkeeping.

    Why: a planner query is ~70 tokens, so each op works on a tiny tensor and costs dispatch,
    not arithmetic. Transformers' generic path (cache objects, mask preparation, keyword
    plumbing, output classes, rotate_half's negation and copies) adds ~12 % to a query
    (bench_planner.py). The model's own modules (packed linears included) are used as they
    are; nothing is copied.
    """

    def __init__(self, model: torch.nn.Module) -> None:
        if not supports(model):
            raise ValueError(f"{type(model).__name__} is not a plain Llama model; "
                             "LeanLlama supports model_type 'llama' with default RoPE")
        cfg = model.config
        self.model = model
        self.layers = list(model.model.layers)
        self.heads = cfg.num_attention_heads
        self.kv_heads = cfg.num_key_value_heads
        self.head_dim = getattr(cfg, "head_dim", None) or cfg.hidden_size // self.heads
        self.eps = cfg.rms_norm_eps
        self.inv_freq = model.model.rotary_emb.inv_freq  # (head_dim / 2,) float32

    def _norm(self, x: torch.Tensor, weight: torch.Tensor) -> torch.Tensor:
        # Llama's RMSNorm: statistics in fp32, cast back before the weight (HF's order).
        xf = x.float()
        return weight * (xf * torch.rsqrt(xf.pow(2).mean(-1, keepdim=True) + self.eps)).to(x.dtype)

    def _rope(self, positions: torch.Tensor, dtype: torch.dtype) -> tuple[torch.Tensor, ...]:
        freqs = positions[:, None].float() * self.inv_freq[None]  # (n, head_dim / 2)
        emb = torch.cat((freqs, freqs), -1)
        cos, sin = emb.cos().to(dtype), emb.sin().to(dtype)
        half = self.head_dim // 2
        # rotate_half(x) * sin == roll(x, half) * [-sin_1, sin_2]: one op instead of four.
        sin = torch.cat((-sin[:, :half], sin[:, half:]), -1)
        return cos[None, :, None, :], sin[None, :, None, :]  # (1, n, 1, head_dim)

    def forward(self, tokens: torch.Tensor, positions: torch.Tensor, mask: torch.Tensor | None,
                past: list[LayerKV] | None = None, rows: torch.Tensor | None = None,
                head: torch.Tensor | None = None) -> tuple[torch.Tensor | None, list[LayerKV]]:
        """Logits at `rows` (None: no vocabulary projection) and every layer's keys/values
        (past ones first). tokens, positions: (n,); mask: additive, (n, past + n), None for
        causal attention; past: the cached prefix, None for none; head: (k, hidden) rows of the
        output projection to use instead of all of it (logits of k tokens only)."""
        if mask is None and past:
            raise ValueError("a forward after a cached prefix needs an explicit mask "
                             "(sdpa's is_causal would align the prefix wrongly)")
        n, half, hd = tokens.shape[0], self.head_dim // 2, self.head_dim
        x = self.model.model.embed_tokens(tokens)  # (n, hidden)
        cos, sin = self._rope(positions, x.dtype)
        kv: list[LayerKV] = []
        for i, layer in enumerate(self.layers):
            att, mlp = layer.self_attn, layer.mlp
            h = self._norm(x, layer.input_layernorm.weight)
            q = att.q_proj(h).view(1, n, self.heads, hd)
            k = att.k_proj(h).view(1, n, self.kv_heads, hd)
            v = att.v_proj(h).view(1, n, self.kv_heads, hd).transpose(1, 2)
            q = (q * cos + q.roll(half, -1) * sin).transpose(1, 2)  # (1, heads, n, hd)
            k = (k * cos + k.roll(half, -1) * sin).transpose(1, 2)
            if past:
                k, v = torch.cat((past[i][0], k), 2), torch.cat((past[i][1], v), 2)
            kv.append((k, v))
            o = F.scaled_dot_product_attention(q, k, v, attn_mask=mask, is_causal=mask is None,
                                               enable_gqa=self.heads != self.kv_heads)
            x = x + att.o_proj(o.transpose(1, 2).reshape(n, self.heads * hd))
            h = self._norm(x, layer.post_attention_layernorm.weight)
            x = x + mlp.down_proj(F.silu(mlp.gate_proj(h)) * mlp.up_proj(h))
        if rows is None:
            return None, kv
        h = self._norm(x[rows], self.model.model.norm.weight)  # (rows, hidden)
        return (self.model.lm_head(h) if head is None else h @ head.T), kv
