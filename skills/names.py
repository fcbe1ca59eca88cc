"""The names of the skills and of the actors that run them, importable without the simulator."""

SKILLS = ("navigate", "pick", "place")  # one trained policy each (Navigate serves both targets)
ACTORS = ("scripted", "learned")  # the privileged-state experts, or the shipped checkpoints
