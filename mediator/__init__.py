"""The mediator: when to ask the LLM planner (When2Ask) against the paper's baselines, the
rollout engine, PPO training and evaluation."""
