"""PPO training of the asking policy on a task given as an argument (MiniGrid): its config, the
rollout engine over the task and the policy's export; the run is trainer.py's."""

from __future__ import annotations

from dataclasses import asdict, dataclass

from when2ask_manip.config_args import setting
from when2ask_manip.engine import EngineConfig
from when2ask_manip.mediator.ppo import make_ppo
from when2ask_manip.mediator.protocol import TaskMediatorConfig
from when2ask_manip.mediator.task_env import SkillTask, TaskVecEnv
from when2ask_manip.mediator.trainer import TrainConfig, start_run, train_run
from when2ask_manip.mediator.validation import (
    HeldOutValidation,
    held_in,
    task_validation_schedule,
)


@dataclass(frozen=True)
class TrainTaskConfig(TrainConfig):
    """One training run of the asking policy on a task (TrainConfig's settings, its task)."""

    task: str = "minigrid-colored-door-key"  # evaluate --task name
    # the task mediator MDP (TrainConfig's, with the running option's status as input)
    mediator: TaskMediatorConfig = TaskMediatorConfig(option_status=True,
                                                      ask_on_termination=True)
    # the rollout engine: 8 envs in this process (the grid envs are cheap: worker processes
    # would cost more than they save), one torch thread (PPO and the planner)
    engine: EngineConfig = EngineConfig(num_envs=8, workers=0, torch_threads=1)
    out_dir: str = "runs/minigrid"  # checkpoints, TensorBoard logs, curves
    val_episodes: int = setting(100, low=1)  # episodes per held-out evaluation (of the
    # task's last 100 training seeds)


def make_task_env(task: SkillTask, planner, config: TrainTaskConfig):
    """The rollout engine's `engine.num_envs` task mediators sharing one planner; episode k
    on the task's training seed (seed + k) mod their number."""
    return TaskVecEnv(task, planner, config.mediator, engine=config.engine, seed=config.seed)


def train_task_mediator(config: TrainTaskConfig, task: SkillTask, planner) -> dict:
    """Trains (or resumes) the asking policy on `task` with `planner`; writes last.zip,
    asking_policy.pt, curves.json and curves.png under out_dir."""
    import torch

    from when2ask_manip.mediator.checkpoint import save_asking_policy
    from when2ask_manip.mediator.frame_policy import GRID_POLICY_KWARGS
    from when2ask_manip.paths import git_sha

    torch.set_num_threads(config.engine.torch_threads)
    out = start_run(config)
    train_task = held_in(task) if config.val_every else task
    venv = make_task_env(train_task, planner, config)
    validate = None
    if config.val_every:  # an engine of its own on the held-out training seeds
        validate = HeldOutValidation(
            lambda: TaskVecEnv(task, planner, config.mediator, engine=config.engine),
            task_validation_schedule(task, config.val_episodes))

    def new_model():
        return make_ppo(venv, config.ppo, config.seed, GRID_POLICY_KWARGS, out)

    def export(model) -> str:
        sha = git_sha()
        save_asking_policy(model.policy, out / "asking_policy.pt", asdict(config),
                           int(model.num_timesteps), sha)
        return sha

    return train_run(config, venv, new_model, export, f"train {config.task}", validate)
