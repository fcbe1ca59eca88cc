"""LoRA fine-tuning of the bundled planner model on (facts -> option) prompts."""

from __future__ import annotations

import json
import math
import random
import time
from dataclasses import asdict, dataclass
from pathlib import Path

from when2ask_manip.options import Option
from when2ask_manip.planner.local_model import LocalModel
from when2ask_manip.planner.prompts import TUNED_TEMPLATE, PromptTemplate
from when2ask_manip.planner.vocabulary import APPLE_VISIBLE, AUGMENT_PHRASINGS

LR_SCHEDULES = ("constant", "cosine")


@dataclass(frozen=True)
class FinetuneConfig:
    """LoRA hyper-parameters and the schedule."""

    template: str = TUNED_TEMPLATE  # prompt the adapter is tuned for (and used with)
    steps: int = 400  # optimiser steps
    batch_size: int = 8  # prompts per step
    lr: float = 1e-3  # AdamW learning rate
    rank: int = 8  # LoRA rank
    alpha: int = 16  # LoRA scale numerator
    dropout: float = 0.05  # LoRA dropout
    shuffles: int = 6  # random fact orders per distinct training observation
    paraphrases: int = 16  # random re-wordings (from AUGMENT_PHRASINGS) per observation
    seed: int = 0  # data order and initialisation
    lr_schedule: str = "cosine"  # "constant", or "cosine": linear warm-up, cosine decay to 0
    warmup_steps: int = 20  # cosine schedule only: steps of linear warm-up
    top_layers: int = 0  # LoRA on the last this many decoder layers only (0: all): backward
    # then stops there, a few times cheaper on a CPU

    def __post_init__(self) -> None:
        if self.lr_schedule not in LR_SCHEDULES:
            raise ValueError(f"lr_schedule={self.lr_schedule!r}; allowed: {LR_SCHEDULES}")
        if self.steps < 1 or not 0 <= self.warmup_steps < self.steps:
            raise ValueError(f"steps={self.steps}, warmup_steps={self.warmup_steps}: need "
                             "steps >= 1 and 0 <= warmup_steps < steps")


def lr_factor(step: int, config: FinetuneConfig) -> float:
    """Multiplier of config.lr at optimiser step `step` (0-based)."""
    if config.lr_schedule == "constant":
        return 1.0
    if step < config.warmup_steps:
        return (step + 1) / config.warmup_steps
    progress = (step - config.warmup_steps) / max(1, config.steps - config.warmup_steps)
    return 0.5 * (1.0 + math.cos(math.pi * progress))


def build_examples(observations: list[tuple[list[str], Option]], shuffles: int,
                   paraphrases: int, seed: int) -> list[tuple[list[str], Option]]:
    """Each distinct observation as listed, in `shuffles` random fact orders, and in
    `paraphrases` random re-wordings (each fact canonical or one of its augment phrases).

    Every observation also comes with "apple is visible" toggled: the head camera's view of
    the apple is the one fact the plan never depends on, and the arm hides or shows the apple
    at random, so the tuned planner must not read anything into it."""
    rng = random.Random(seed)
    out, seen = [], set()
    toggled = [([f for f in facts if f != APPLE_VISIBLE] if APPLE_VISIBLE in facts
                else [APPLE_VISIBLE, *facts], answer) for facts, answer in observations]
    for facts, answer in [*observations, *toggled]:
        variants = [list(facts)] + [rng.sample(list(facts), len(facts)) for _ in range(shuffles)]
        for _ in range(paraphrases):
            worded = [rng.choice((f, *AUGMENT_PHRASINGS[f])) for f in facts]
            variants.append(rng.sample(worded, len(worded)))
        for v in variants:
            if tuple(v) not in seen:
                seen.add(tuple(v))
                out.append((v, answer))
    return out


def train_lora(observations: list[tuple[list[str], Option]], out_dir: Path,
               config: FinetuneConfig, log=print,
               written: list[tuple[list[str], Option]] = ()) -> dict:
    """Tunes a LoRA adapter on the bundled model; saves it (fp16) with its training facts.
    `written`: more (facts, answer) examples taken as they are (free-form fact lists, which
    the vocabulary's augmentation does not apply to)."""
    examples = build_examples(observations, config.shuffles, config.paraphrases, config.seed)
    examples += [(list(facts), answer) for facts, answer in written]
    lm = LocalModel(dtype="float32")
    template = PromptTemplate.load(config.template)
    rows = prompt_rows(lm, [(template.messages(facts), answer.value)
                            for facts, answer in examples])
    return tune_rows(lm, rows, out_dir, config, [f for f, _ in examples],
                     {"distinct_observations": len(observations),
                      "written_examples": len(written)}, log)


def prompt_rows(lm: LocalModel, pairs: list[tuple[list[dict], str]]
                ) -> list[tuple[list[int], list[int]]]:
    """(prompt ids, answer ids) of (chat messages, answer) pairs, tokenised exactly as
    LocalModel.score reads them: prefix, query and answer apart."""
    rows = []
    for messages, answer in pairs:
        prefix, query = lm.split_prompt(messages)
        p = (lm.tokenizer(prefix, add_special_tokens=False).input_ids
             + lm.tokenizer(query, add_special_tokens=False).input_ids)
        rows.append((p, lm.tokenizer(answer + lm.answer_suffix(),
                                     add_special_tokens=False).input_ids))
    return rows


def _top_layers(model, top: int) -> list[int] | None:
    if not top:
        return None
    n = model.config.num_hidden_layers
    if not 0 < top <= n:
        raise ValueError(f"top_layers={top!r} is not allowed; the model has {n} layers")
    return list(range(n - top, n))


def tune_rows(lm: LocalModel, rows: list[tuple[list[int], list[int]]], out_dir: Path,
              config: FinetuneConfig, training_facts: list, meta: dict, log=print) -> dict:
    """Tunes a LoRA adapter of `lm` (float32) on (prompt ids, answer ids) rows; saves it
    (fp16, atomically) with its training facts and a training.json of `meta` and the run."""
    import torch
    from peft import LoraConfig, get_peft_model

    torch.manual_seed(config.seed)
    peft_config = LoraConfig(r=config.rank, lora_alpha=config.alpha,
                             lora_dropout=config.dropout, task_type="CAUSAL_LM",
                             target_modules=["q_proj", "k_proj", "v_proj", "o_proj",
                                             "gate_proj", "up_proj", "down_proj"],
                             layers_to_transform=_top_layers(lm.model, config.top_layers))
    model = get_peft_model(lm.model, peft_config)
    model.train()
    optimizer = torch.optim.AdamW([p for p in model.parameters() if p.requires_grad],
                                  lr=config.lr)
    schedule = torch.optim.lr_scheduler.LambdaLR(optimizer, lambda k: lr_factor(k, config))
    rng = random.Random(config.seed)
    pad = lm.tokenizer.pad_token_id or 0
    start = time.perf_counter()
    losses = []
    for step in range(config.steps):
        batch = rng.sample(rows, min(config.batch_size, len(rows)))
        length = max(len(p) + len(a) for p, a in batch)
        keep = max(len(a) for _, a in batch) + 1
        # Left padding puts every answer at the end, so only the last `keep` positions need
        # logits (the 49k-word output layer is a fifth of the model's cost); explicit position
        # ids keep each prompt's positions as they are at inference.
        ids = torch.full((len(batch), length), pad)
        mask = torch.zeros((len(batch), length), dtype=torch.long)
        targets = torch.full((len(batch), keep), -100)
        for i, (p, a) in enumerate(batch):
            seq = p + a
            ids[i, length - len(seq):] = torch.tensor(seq)
            mask[i, length - len(seq):] = 1
            targets[i, keep - len(a):] = torch.tensor(a)
        positions = (mask.cumsum(1) - 1).clamp(min=0)
        logits = model(input_ids=ids, attention_mask=mask, position_ids=positions,
                       logits_to_keep=keep + 1).logits[:, :-1]  # predictions of the last keep
        loss = torch.nn.functional.cross_entropy(logits.reshape(-1, logits.shape[-1]).float(),
                                                 targets.reshape(-1), ignore_index=-100)
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        schedule.step()
        losses.append(loss.item())
        if step % 10 == 0 or step == config.steps - 1:
            log(f"step {step:4d}  loss {losses[-1]:.4f}  {time.perf_counter() - start:.0f} s",
                flush=True)
    model.eval()
    out_dir = Path(out_dir)
    tmp = out_dir.with_name(f".{out_dir.name}.tmp")
    model.half()  # the adapter ships in fp16 (a few MB)
    model.save_pretrained(tmp)
    (tmp / "README.md").unlink(missing_ok=True)  # peft's empty model-card template
    (tmp / "training_facts.json").write_text(json.dumps(training_facts, indent=0))
    meta = {"config": asdict(config), "examples": len(rows), **meta, "final_loss": losses[-1],
            "wall_time_s": time.perf_counter() - start, "base_model": lm.name}
    (tmp / "training.json").write_text(json.dumps(meta, indent=1))
    if out_dir.exists():
        import shutil

        shutil.rmtree(out_dir)
    tmp.rename(out_dir)
    return meta
