"""MiniGrid as a mediator task: the rooms' MediatorTask, options, translator and tables."""
