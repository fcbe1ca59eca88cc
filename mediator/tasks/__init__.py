"""The tasks the mediator runs, one folder a task (Pick&Place, MiniGrid)."""
