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
# no gates, the skills terminate on their own outputs, as the paper's do; "habitat": no gates,
# and skills trained and judged on habitat-lab's own definitions (Navigate's NavToObjSuccess,
# Pick and Place that drive the base from up to 2 m away: skills/termination.py).
SKILL_RULES = {"gated": (NAV_STOP_GATE, PICK_GRIP_GATE), "network": ("none", "none"),
               "habitat": ("none", "none")}
SKILL_RULE = "gated"
# Whose definitions a skill is trained on and judged by: "benchmark" (Navigate's sensed success
# test, Pick and Place with the arm alone from near the standing point) or "habitat"
# (habitat-lab's: Navigate's NavToObjSuccess, Pick and Place driving the base from up to 2 m
# away; skills/termination.py has the values and where they come from).
SKILL_DEFINITIONS = ("benchmark", "habitat")
# Whose skill definitions each regime's skills were trained on and are judged by (the
# scripted experts too).
SKILL_RULE_DEFINITIONS = {"gated": "benchmark", "network": "benchmark", "habitat": "habitat"}


def skill_rule_gates(rules: str) -> tuple[str, str]:
    """(nav_stop_gate, pick_grip_gate) of a skill regime; a ValueError names a bad one."""
    if rules not in SKILL_RULES:
        raise ValueError(f"skill_rules={rules!r} is not allowed; use one of {tuple(SKILL_RULES)}")
    return SKILL_RULES[rules]


def skill_rule_definitions(rules: str) -> str:
    """The skill definitions ("benchmark" or "habitat") of a skill regime."""
    skill_rule_gates(rules)  # names the allowed regimes if this one is not
    return SKILL_RULE_DEFINITIONS[rules]


def regime_label(actor: str, rules: str) -> str:
    """How results name the skills that ran: the regime for the learned actor; "scripted"
    for the experts, with their definitions where they are not the benchmark's."""
    if actor == "learned":
        return rules
    definitions = skill_rule_definitions(rules)
    return "scripted" if definitions == "benchmark" else f"scripted ({definitions})"
