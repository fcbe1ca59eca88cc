"""The names of the skills and of the actors that run them, importable without the simulator."""

SKILLS = ("navigate", "pick", "place")  # one trained policy each (Navigate serves both targets)
ACTORS = ("scripted", "learned")  # the privileged-state experts, or the shipped checkpoints
# The learned Navigate's stop gates (skills/termination.py: navigate_gate has the rule of each)
# and the one the learned actor runs unless told otherwise.
NAV_STOP_GATES = ("halt", "in_hand", "sensed", "none")
NAV_STOP_GATE = "halt"
# The learned Pick's grip gates (skills/termination.py: pick_grip_gate has the rule of each)
# and the one the learned actor runs unless told otherwise.
PICK_GRIP_GATES = ("auto", "hold", "none")
PICK_GRIP_GATE = "auto"
# Skill regimes by name (--skill-rules): which termination and grip rules the learned skills run
# beside their networks. "gated": the shipped hand-written gates (Navigate halts where its
# sensed test holds with the base still, Pick closes where the apple is in reach); "network":
# no gates, the skills terminate on their own outputs, as the paper's do.
SKILL_RULES = {"gated": (NAV_STOP_GATE, PICK_GRIP_GATE), "network": ("none", "none")}
SKILL_RULE = "gated"


def skill_rule_gates(rules: str) -> tuple[str, str]:
    """(nav_stop_gate, pick_grip_gate) of a skill regime; a ValueError names a bad one."""
    if rules not in SKILL_RULES:
        raise ValueError(f"skill_rules={rules!r} is not allowed; use one of {tuple(SKILL_RULES)}")
    return SKILL_RULES[rules]
