"""Pick&Place's shipped asking policies: the mediator experiment's skill regime and the checkpoint
file of each learned method per actor and regime."""

from __future__ import annotations

from pathlib import Path

from when2ask_manip.mediator.methods import LEARNED
from when2ask_manip.paths import assets_dir
from when2ask_manip.skills.names import ACTORS, skill_rule_gates

# The learned skills' regime of the mediator experiment (demo, evaluate, train-mediator): the
# one with the largest oracle headroom over Hard-coded (best-of beside it), measured before any
# When2Ask result (docs/headroom.md: habitat's oracle +12.0 points, network's +3.0, gated's
# +2.0). The skills' own commands default to skills.names.SKILL_RULE.
EXPERIMENT_SKILL_RULE = "habitat"
# The shipped checkpoint of each learned method, per actor it was trained with (its JSON says
# how it was trained).
SHIPPED_FILES = {
    ("when2ask", "scripted"): "when2ask_asking_policy.pt",
    ("when2ask", "learned"): "when2ask_asking_policy_learned.pt",
    ("never", "scripted"): "never_policy.pt",
    ("never", "learned"): "never_policy_learned.pt",
}
# A learned-actor policy trained in one skill regime, where it has its own file (the regime's
# When2Ask, trained with asks at termination); the other regimes use
# SHIPPED_FILES[method, "learned"] (for When2Ask: the policy both were trained from).
REGIME_FILES = {("when2ask", "network"): "when2ask_asking_policy_learned_network.pt",
                ("when2ask", "gated"): "when2ask_asking_policy_learned_gated.pt",
                ("when2ask", "habitat"): "when2ask_asking_policy_learned_habitat.pt",
                ("never", "habitat"): "never_policy_learned_habitat.pt"}


def shipped_policy(method: str, actor: str = "scripted", skill_rules: str | None = None) -> Path:
    """Where a learned method's checkpoint for `actor`'s skills ships:
    assets/checkpoints/<REGIME_FILES[method, skill_rules]> for a learned actor whose regime has
    its own, else <SHIPPED_FILES[method, actor]>."""
    if method not in LEARNED:
        raise ValueError(f"method={method!r} has no checkpoint; the learned ones are {LEARNED}")
    if actor not in ACTORS:
        raise ValueError(f"actor={actor!r} is not allowed; use one of {ACTORS}")
    if skill_rules is not None:
        skill_rule_gates(skill_rules)  # names the allowed regimes if this one is not
    name = REGIME_FILES.get((method, skill_rules)) if actor == "learned" else None
    return assets_dir() / "checkpoints" / (name or SHIPPED_FILES[method, actor])
