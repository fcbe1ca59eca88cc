"""The tasks the mediator runs besides Pick&Place, one folder a task."""
