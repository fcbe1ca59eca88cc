"""PPO training of the asking policy on a task given as an argument (MiniGrid): SB3 envs in
this process, checkpoints, resume, learning curves."""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path

from when2ask_manip.atomic import write_json_atomic
from when2ask_manip.config_args import check_fields, setting
from when2ask_manip.mediator.ppo import PPOConfig, entropy_schedule, make_ppo
from when2ask_manip.mediator.protocol import TaskMediatorConfig
from when2ask_manip.mediator.task_env import MediatorTask, TaskMediatorEnv
from when2ask_manip.mediator.train import ppo_loop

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
    num_envs: int = setting(8, low=1)  # envs stepped together (in this process)
    ppo: PPOConfig = PPOConfig()  # PPO's settings (rollout, minibatch, lr, entropy, gamma)
    out_dir: str = "runs/minigrid"  # checkpoints, TensorBoard logs, curves
    checkpoint_every: int = setting(8192, low=1)  # steps between atomic checkpoints
    resume: bool = False  # continue from out_dir/last.zip
    torch_threads: int = setting(1, low=1)  # torch threads (PPO and the planner)

    def __post_init__(self) -> None:
        check_fields(self)


def make_task_env(task: MediatorTask, planner, config: TrainTaskConfig):
    """`num_envs` task mediators sharing one planner, as an SB3 DummyVecEnv (the grid envs
    are cheap: worker processes would cost more than they save)."""
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import DummyVecEnv

    return DummyVecEnv([lambda: Monitor(TaskMediatorEnv(task, planner, config.mediator))
                        for _ in range(config.num_envs)])


def train_task_mediator(config: TrainTaskConfig, task: MediatorTask, planner) -> dict:
    """Trains (or resumes) the asking policy on `task` with `planner`; writes last.zip,
    asking_policy.pt, curves.json and curves.png under out_dir."""
    import torch

    from when2ask_manip.mediator.checkpoint import save_asking_policy
    from when2ask_manip.mediator.frame_policy import GRID_POLICY_KWARGS
    from when2ask_manip.paths import git_sha

    torch.set_num_threads(config.torch_threads)
    out = Path(config.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    write_json_atomic(out / "run_config.json", asdict(config))
    venv = make_task_env(task, planner, config)
    venv.seed(config.seed)

    def new_model():
        return make_ppo(venv, config.ppo, config.seed, GRID_POLICY_KWARGS, out)

    def export(model) -> str:
        sha = git_sha()
        save_asking_policy(model.policy, out / "asking_policy.pt", asdict(config),
                           int(model.num_timesteps), sha)
        return sha

    _, meta = ppo_loop(venv, new_model, out, config.total_steps, config.checkpoint_every,
                       config.resume, TASK_MEASURES, export, f"train {config.task}",
                       config.mediator.ask_on_termination,
                       keep_unless_changed=config.mediator.keep_unless_changed,
                       ent_coef_at=entropy_schedule(config.ppo, config.total_steps),
                       decide_every=config.mediator.decide_every)
    meta = {"config": asdict(config), **meta}
    write_json_atomic(out / "training.json", meta)
    return meta
