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
