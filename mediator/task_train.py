"""PPO training of the asking policy on a task given as an argument (MiniGrid): its config, the
rollout engine over the task and the policy's export; the loop is trainer.py's."""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path

from when2ask_manip.atomic import write_json_atomic
from when2ask_manip.config_args import check_fields, setting
from when2ask_manip.engine import EngineConfig
from when2ask_manip.mediator.ppo import PPOConfig, entropy_schedule, make_ppo
from when2ask_manip.mediator.protocol import TaskMediatorConfig
from when2ask_manip.mediator.task_env import MediatorTask, TaskVecEnv
from when2ask_manip.mediator.trainer import ppo_loop
from when2ask_manip.mediator.validation import (
    HeldOutValidation,
    held_in,
    task_validation_schedule,
)

TASK_MEASURES = ("success", "interactions")


@dataclass(frozen=True)
class TrainTaskConfig:
    """One training run of the asking policy on a task."""

    task: str = "minigrid-colored-door-key"  # evaluate --task name
    seed: int = 0  # PPO and environment seed
    # the task mediator MDP it trains in (eq. 1's penalty, the frames, the option status: on,
    # asks at termination: on, as the authors' code; the policy learns the asks in between)
    mediator: TaskMediatorConfig = TaskMediatorConfig(option_status=True,
                                                      ask_on_termination=True)
    total_steps: int = setting(50_000, low=1)  # mediator steps
    # the rollout engine: 8 envs in this process (the grid envs are cheap: worker processes
    # would cost more than they save), one torch thread (PPO and the planner)
    engine: EngineConfig = EngineConfig(num_envs=8, workers=0, torch_threads=1)
    ppo: PPOConfig = PPOConfig()  # PPO's settings (rollout, minibatch, lr, entropy, gamma)
    out_dir: str = "runs/minigrid"  # checkpoints, TensorBoard logs, curves
    checkpoint_every: int = setting(8192, low=1)  # steps between atomic checkpoints
    resume: bool = False  # continue from out_dir/last.zip
    val_every: int = setting(0, low=0)  # steps between held-out evaluations of the argmax
    # policy (0: none); with them, training draws from all but the task's last 100 training
    # seeds, and those are the validation episodes' (mediator/validation.py)
    val_episodes: int = setting(100, low=1)  # episodes per held-out evaluation

    def __post_init__(self) -> None:
        check_fields(self)


def make_task_env(task: MediatorTask, planner, config: TrainTaskConfig):
    """The rollout engine's `engine.num_envs` task mediators sharing one planner; episode k
    on the task's training seed (seed + k) mod their number."""
    return TaskVecEnv(task, planner, config.mediator, engine=config.engine, seed=config.seed)


def train_task_mediator(config: TrainTaskConfig, task: MediatorTask, planner) -> dict:
    """Trains (or resumes) the asking policy on `task` with `planner`; writes last.zip,
    asking_policy.pt, curves.json and curves.png under out_dir."""
    import torch

    from when2ask_manip.mediator.checkpoint import save_asking_policy
    from when2ask_manip.mediator.frame_policy import GRID_POLICY_KWARGS
    from when2ask_manip.paths import git_sha

    torch.set_num_threads(config.engine.torch_threads)
    out = Path(config.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    write_json_atomic(out / "run_config.json", asdict(config))
    train_task = held_in(task) if config.val_every else task
    venv = make_task_env(train_task, planner, config)
    validate = None
    if config.val_every:  # an engine of its own on the held-out training seeds
        validate = HeldOutValidation(
            lambda: TaskVecEnv(task, planner, config.mediator, engine=config.engine),
            task_validation_schedule(task, config.val_episodes), ("success",))

    def new_model():
        return make_ppo(venv, config.ppo, config.seed, GRID_POLICY_KWARGS, out)

    def export(model) -> str:
        sha = git_sha()
        save_asking_policy(model.policy, out / "asking_policy.pt", asdict(config),
                           int(model.num_timesteps), sha)
        return sha

    _, meta = ppo_loop(venv, new_model, out, config.total_steps, config.checkpoint_every,
                       config.resume, TASK_MEASURES, export, f"train {config.task}",
                       config.mediator.ask_on_termination, validate, config.val_every,
                       keep_unless_changed=config.mediator.keep_unless_changed,
                       ent_coef_at=entropy_schedule(config.ppo, config.total_steps),
                       decide_every=config.mediator.decide_every)
    meta = {"config": asdict(config), **meta}
    write_json_atomic(out / "training.json", meta)
    return meta
