"""MiniGrid as a mediator task: the rooms' SkillTask, options, translator and tables."""
