"""Pick&Place as a mediator task: its MDP core and env, the rollout engine's lanes with the learned
skills batched, the translator, the trainer's config, the oracle, hand-off studies and the demo."""
