"""PPO training of any task's asking policy (SB3): the run's config, the loop with its
checkpoints, resume, diagnostics and held-out validation, and the learning curves it draws."""

from __future__ import annotations

import json
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
from tqdm import tqdm

from when2ask_manip.atomic import save_figure_atomic, write_atomic, write_json_atomic
from when2ask_manip.config_args import check_fields, setting
from when2ask_manip.engine import EngineConfig
from when2ask_manip.mediator.ppo import PPOConfig, entropy_schedule
from when2ask_manip.mediator.protocol import TaskMediatorConfig


@dataclass(frozen=True)
class TrainConfig:
    """One training run of an asking policy: the settings every task's run has. A task's run
    config subclasses it, adding its own fields and its own defaults for the engine, the
    mediator MDP, the output folder and the validation's size."""

    seed: int = 0  # PPO and environment seed
    total_steps: int = setting(50_000, low=1)  # mediator steps
    engine: EngineConfig = EngineConfig()  # the rollout engine (envs, workers, threads)
    # the mediator MDP it trains in (eq. 1's penalty, the frames, the option status, asks at
    # termination: on, as the authors' code; the policy learns the asks in between)
    mediator: TaskMediatorConfig = TaskMediatorConfig(ask_on_termination=True)
    ppo: PPOConfig = PPOConfig()  # PPO's settings (rollout, minibatch, lr, entropy, gamma)
    out_dir: str = "runs/mediator"  # checkpoints, TensorBoard logs, curves
    checkpoint_every: int = setting(8192, low=1)  # steps between atomic checkpoints
    resume: bool = False  # continue from out_dir/last.zip
    val_every: int = setting(0, low=0)  # steps between held-out evaluations of the argmax
    # policy (0: none); with them, training leaves out the episodes the validation runs
    # (the task's last training specs or seeds: mediator/validation.py)
    val_episodes: int = setting(50, low=1)  # episodes per held-out evaluation

    def __post_init__(self) -> None:
        check_fields(self)


def start_run(config: TrainConfig) -> Path:
    """The run's folder, made, with its run_config.json (written before any env starts)."""
    out = Path(config.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    write_json_atomic(out / "run_config.json", asdict(config))
    return out


def train_run(config: TrainConfig, venv, new_model, export, desc: str, validate=None) -> dict:
    """ppo_loop on `venv` (a task_env.TaskVecEnv) with the run's settings (its protocol flags
    say which decisions were forced, its entropy schedule the bonus per update; the curves
    hold its task's measures and the interactions); training.json at the end. Returns its
    metadata: the config, steps, updates, wall time, git sha and validation rows."""
    m = config.mediator
    measures = (*venv.task.measures, "interactions")
    _, meta = ppo_loop(venv, new_model, Path(config.out_dir), config.total_steps,
                       config.checkpoint_every, config.resume, measures, export, desc,
                       m.ask_on_termination, validate, config.val_every,
                       keep_unless_changed=m.keep_unless_changed,
                       ent_coef_at=entropy_schedule(config.ppo, config.total_steps),
                       decide_every=m.decide_every)
    meta = {"config": asdict(config), **meta}
    write_json_atomic(Path(config.out_dir) / "training.json", meta)
    return meta

# The diagnostics that go to TensorBoard too (every one goes to diagnostics.json).
DIAGNOSTICS_LOGGED = ("explained_variance", "forced_share", "ask_rate_free",
                      "ask_changed_adv", "ask_unchanged_adv", "keep_changed_adv")


def ppo_loop(venv, new_model, out: Path, total_steps: int, checkpoint_every: int,
             resume: bool, measures: tuple[str, ...], export, desc: str,
             ask_on_termination: bool = False, validate=None, val_every: int = 0,
             keep_unless_changed: bool = False, ent_coef_at=None,
             decide_every: int = 0) -> tuple:
    """PPO on `venv` to `total_steps`: from out/last.zip if `resume` and it exists, else
    new_model(); atomic checkpoints (last.zip, curves.json, diagnostics.json, progress.json
    and export(model), the self-describing policy) every `checkpoint_every` steps, between
    rollouts; curves.png. `measures`: the info keys averaged per rollout over its finished
    episodes; diagnostics.json: per rollout, the critic's fit and the advantages of the asks
    (ask_diagnostics.py; `ask_on_termination`, `keep_unless_changed` and `decide_every` say
    which decisions were forced);
    validation.json: `validate(model)` (held-out episodes, mediator/validation.py) before the
    first update, every `val_every` steps and at the end; `ent_coef_at(step)`, if given,
    sets each update's entropy coefficient (TensorBoard: train/ent_coef_now). Returns
    (model, {steps, updates, wall_time_s, git_sha, validation})."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback

    from when2ask_manip.mediator.ask_diagnostics import AskDiagnostics

    last = out / "last.zip"
    curves_path, diag_path = out / "curves.json", out / "diagnostics.json"
    curves: list[dict] = json.loads(curves_path.read_text()) if (
        resume and curves_path.is_file()) else []
    diagnostics: list[dict] = json.loads(diag_path.read_text()) if (
        resume and diag_path.is_file()) else []
    val_path = out / "validation.json"
    validation: list[dict] = json.loads(val_path.read_text()) if (
        resume and val_path.is_file()) else []
    # Training wall time of the segments before this one (written with every checkpoint).
    progress_path = out / "progress.json"
    wall_before = float(json.loads(progress_path.read_text())["wall_s"]) if (
        resume and last.is_file() and progress_path.is_file()) else 0.0
    model = PPO.load(last, env=venv, device="cpu") if resume and last.is_file() else new_model()

    class Curves(BaseCallback):
        """Per finished episode: its measures; checkpoints on a schedule."""

        def __init__(self) -> None:
            super().__init__()
            self.episodes: list[dict] = []
            self.next_save = model.num_timesteps + checkpoint_every
            self.bar = tqdm(desc=desc, unit="ep")
            self.diag = AskDiagnostics(venv.num_envs, ask_on_termination, keep_unless_changed,
                                       decide_every)
            self.train_episodes = sum(c["episodes"] for c in curves)
            self.next_val = validation[-1]["step"] + val_every if validation else 0

        def _on_step(self) -> bool:
            self.diag.on_step(self.locals["infos"], self.locals["dones"])
            for done, info in zip(self.locals["dones"], self.locals["infos"], strict=True):
                if done:
                    self.episodes.append({k: float(info.get(k, 0)) for k in measures})
                    self.train_episodes += 1
                    self.bar.update()
            if self.num_timesteps % 256 < len(self.locals["dones"]):
                self.bar.set_postfix(steps=self.num_timesteps, refresh=False)
            return True

        def validate(self) -> None:
            """One held-out evaluation of the policy as it is now, kept and written."""
            row = {"step": int(model.num_timesteps), "train_episodes": self.train_episodes,
                   **validate(model)}
            validation.append(row)
            write_json_atomic(val_path, validation)
            for k in (*measures,):
                if k in row:
                    self.logger.record(f"validation/{k}", row[k])

        def _on_rollout_start(self) -> None:
            if validate is not None and self.num_timesteps >= self.next_val:
                self.validate()
                while self.next_val <= self.num_timesteps:
                    self.next_val += val_every
            # Only here, after the last rollout's update: a checkpoint taken inside a rollout
            # counts steps that no update used, and a resume from it would skip them.
            if self.num_timesteps >= self.next_save:
                self._save()
                while self.next_save <= self.num_timesteps:
                    self.next_save += checkpoint_every

        def _on_rollout_end(self) -> None:
            if ent_coef_at is not None:  # SB3 reads model.ent_coef in the update that follows
                self.model.ent_coef = float(ent_coef_at(self.num_timesteps))
                self.logger.record("train/ent_coef_now", self.model.ent_coef)
            buf = self.model.rollout_buffer  # its advantages are computed by now
            row = self.diag.summary(buf.actions, buf.advantages, buf.values, buf.returns)
            diagnostics.append({"step": int(self.num_timesteps), **row})
            for k, v in row.items():
                if isinstance(v, float) and k in DIAGNOSTICS_LOGGED:
                    self.logger.record(f"asks/{k}", v)
            if self.episodes:
                mean = {k: float(np.mean([e[k] for e in self.episodes])) for k in measures}
                curves.append({"step": int(self.num_timesteps), "episodes": len(self.episodes),
                               **mean})
                for k, v in mean.items():
                    self.logger.record(f"mediator/{k}", v)
                self.episodes = []

        def _save(self) -> None:
            write_atomic(last, model.save, suffix=".zip")
            write_json_atomic(curves_path, curves)
            write_json_atomic(diag_path, diagnostics)
            write_json_atomic(progress_path, {"steps": int(model.num_timesteps),
                                        "updates": int(model._n_updates),
                                        "wall_s": wall_before + time.perf_counter() - start})
            # The self-describing policy too, so that an interrupted run leaves a usable one.
            export(model)

    start = time.perf_counter()
    callback = Curves()
    remaining = max(0, total_steps - model.num_timesteps)
    try:
        model.learn(total_timesteps=remaining, callback=callback, reset_num_timesteps=False)
        if validate is not None and (not validation or
                                     validation[-1]["step"] < model.num_timesteps):
            callback.validate()
        callback._save()
    finally:
        callback.bar.close()
        venv.close()
        if validate is not None:
            validate.close()
    sha = export(model)
    plot_curves(curves, out / "curves.png", measures=measures, validation=validation)
    return model, {"steps": int(model.num_timesteps), "updates": int(model._n_updates),
                   "wall_time_s": wall_before + time.perf_counter() - start, "git_sha": sha,
                   "validation": validation}



STAGE_MEASURES = ("stage1", "stage2", "stage3", "interactions")


def smoothed_curves(curves: list[dict], window: int = 50,
                    measures: tuple[str, ...] = STAGE_MEASURES) -> dict[str, list[float]]:
    """Per rollout: episodes so far, and each measure averaged over the last `window`
    finished episodes (rollouts hold a few episodes each, too few for a readable curve)."""
    out: dict[str, list[float]] = {"episodes": [], **{k: [] for k in measures}}
    recent: list[tuple[int, dict]] = []  # (episodes, rollout) from newest back
    total = 0
    for c in curves:
        total += c["episodes"]
        recent.append((c["episodes"], c))
        while sum(n for n, _ in recent[1:]) >= window:
            recent.pop(0)
        n = sum(k for k, _ in recent)
        out["episodes"].append(total)
        for key in measures:
            out[key].append(sum(k * r[key] for k, r in recent) / n)
    return out


def plot_curves(curves: list[dict], path: Path, window: int = 50, title: str = "",
                measures: tuple[str, ...] = STAGE_MEASURES,
                validation: list[dict] | None = None) -> None:
    """Stage1/2/3 success and interactions per episode against training episodes (the
    paper's Fig. 4), each a running mean over the last `window` episodes. The stage lines
    differ in style as well as colour: where two stages coincide both stay visible. With
    `validation` rows, the held-out argmax policy's last rate (Stage3, a task's success) and
    interactions as markers."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    sm = smoothed_curves(curves, window, measures)
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 3.5))
    styles = [("-", 3.5), ("--", 2.2), (":", 1.6)]
    rates = [k for k in measures if k != "interactions"]
    for k, (style, width) in zip(rates, styles, strict=False):
        ax1.plot(sm["episodes"], sm[k], style, linewidth=width, label=k.capitalize())
    ax1.set(xlabel="training episodes", ylabel=f"success rate (last {window} episodes)",
            ylim=(0, 1.05))
    ax1.legend()
    ax2.plot(sm["episodes"], sm["interactions"], color="tab:red")
    if validation:
        x = [v["train_episodes"] for v in validation]
        goal = rates[-1]  # Stage3, or a task's success
        ax1.plot(x, [v[goal] for v in validation], "o-", color="black", markersize=4,
                 linewidth=1, label=f"{goal.capitalize()}, held-out argmax "
                                    f"({validation[0]['episodes']})")
        ax1.legend()
        ax2.plot(x, [v["interactions"] for v in validation], "o-", color="black",
                 markersize=4, linewidth=1, label="held-out argmax")
        ax2.legend()
    ax2.set(xlabel="training episodes", ylabel="interactions / episode")
    if title:
        fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    save_figure_atomic(fig, path)
