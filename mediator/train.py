"""PPO training of the asking policy (When2Ask) with SB3: checkpoints, resume, learning curves."""

from __future__ import annotations

import json
import time
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np
from tqdm import tqdm

from when2ask_manip.atomic import save_figure_atomic, write_atomic
from when2ask_manip.config_args import check_fields, config_from_dict, setting
from when2ask_manip.engine import EngineConfig
from when2ask_manip.mediator.env import MediatorConfig
from when2ask_manip.mediator.methods import EXPERIMENT_SKILL_RULE, LEARNED, RUN_FILES
from when2ask_manip.mediator.ppo import PPOConfig, entropy_schedule, make_ppo
from when2ask_manip.mediator.validation import (
    TRAIN_SPEC_POOL,
    HeldOutValidation,
    validation_schedule,
)
from when2ask_manip.paths import git_sha
from when2ask_manip.skills.names import (
    ACTORS,
    SKILL_RULES,
    skill_rule_definitions,
    skill_rule_gates,
)

# TrainMediatorConfig's fields that no flag sets: the run's own choices (the training specs,
# the MDP's mode, which its method decides).
DERIVED = ("mediator.split", "mediator.mode", "mediator.skill_definitions",
           "mediator.spec_pool")


@dataclass(frozen=True)
class TrainMediatorConfig:
    """One training run of the asking policy."""

    seed: int = 0  # PPO and environment seed
    total_steps: int = 20_000  # mediator steps
    # the rollout engine: 16 mediator envs, 2 workers, 2 torch threads here (learned skills, PPO)
    engine: EngineConfig = EngineConfig(num_envs=16)
    # the mediator MDP it trains in (eq. 1's penalty, the asking policy's frames and the
    # render the skills read, the option status, asks at termination: on, as the authors'
    # code), on the training specs; its mode follows `method`, its skill definitions
    # `skill_rules` (DERIVED)
    mediator: MediatorConfig = MediatorConfig(ask_on_termination=True)
    ppo: PPOConfig = PPOConfig()  # PPO's settings (rollout, minibatch, lr, entropy, gamma)
    out_dir: str = "runs/mediator"  # checkpoints, TensorBoard logs, curves
    checkpoint_every: int = 4096  # steps between atomic checkpoints
    resume: bool = False  # continue from out_dir/last.zip
    # when2ask: learn when to ask the LLM; never: pick options, no LLM
    method: str = setting("when2ask", choices=LEARNED)
    # skills: the scripted experts or the shipped learned checkpoints
    actor: str = setting("scripted", choices=ACTORS)
    # the skills' regime (SKILL_RULES: gated, network or habitat)
    skill_rules: str = setting(EXPERIMENT_SKILL_RULE, choices=tuple(SKILL_RULES))
    init_from: str = ""  # start from this policy's weights (asking_policy.pt or a PPO .zip);
    # inputs it lacks (e.g. the option status) start with zero weight
    val_every: int = setting(0, low=0)  # steps between held-out evaluations of the argmax
    # policy (0: none); with them, training draws from the first 900 training specs and the
    # last 100 are the validation episodes' (mediator/validation.py)
    val_episodes: int = setting(50, low=1)  # episodes per held-out evaluation

    def __post_init__(self) -> None:
        check_fields(self)
        if self.mediator.split != "train":  # models are chosen on the training specs only
            raise ValueError(f"mediator.split={self.mediator.split!r} is not allowed: the "
                             "asking policy trains on the training specs")
        # The MDP's mode follows the method (Never picks options, no LLM, so it never asks).
        never = self.method == "never"
        # The skills' definitions follow the regime (habitat: habitat-lab's).
        object.__setattr__(self, "mediator", replace(
            self.mediator, mode="options" if never else "ask",
            ask_on_termination=self.mediator.ask_on_termination and not never,
            skill_definitions=skill_rule_definitions(self.skill_rules),
            spec_pool=TRAIN_SPEC_POOL if self.val_every else 0))


def make_training_env(config: TrainMediatorConfig, planner=None, mediator=None):
    """The rollout engine on the training specs (or on `mediator`, the validation's), with
    `planner` or a new one in this process (none for Never)."""
    from when2ask_manip.mediator.vec_env import VecMediatorEnv
    from when2ask_manip.planner import Planner, PlannerConfig

    never = config.method == "never"
    if planner is None and not never:
        planner = Planner(PlannerConfig(threads=config.engine.torch_threads))
    nav_gate, pick_gate = skill_rule_gates(config.skill_rules)
    # SB3 reseeds it with PPO's seed (episode k of env training: reset seed seed + k).
    return VecMediatorEnv(None if never else planner.plan, mediator or config.mediator,
                          actor=config.actor, engine=config.engine, seed=config.seed,
                          plan_many=None if never else planner.plan_many,
                          nav_stop_gate=nav_gate, pick_grip_gate=pick_gate)


def train_mediator(config: TrainMediatorConfig) -> dict:
    """Trains (or resumes) PPO; writes last.zip atomically, curves.json and curves.png."""

    from when2ask_manip.mediator.policy import POLICY_KWARGS

    out = Path(config.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    _write_json(out / "run_config.json", asdict(config))
    venv = make_training_env(config)
    validate = None
    if config.val_every:  # an engine of its own, sharing the training env's planner
        planner = getattr(venv.planner, "__self__", None)  # the bound Planner.plan's owner
        every_spec = replace(config.mediator, spec_pool=0)  # so the held-out ones can be named
        validate = HeldOutValidation(lambda: make_training_env(config, planner, every_spec),
                                     validation_schedule(config.val_episodes))

    def new_model():
        model = make_ppo(venv, config.ppo, config.seed, POLICY_KWARGS, out)
        if config.init_from:
            from when2ask_manip.mediator.checkpoint import init_weights

            init_weights(model.policy, config.init_from)
        return model

    model, meta = ppo_loop(venv, new_model, out, config.total_steps, config.checkpoint_every,
                           config.resume, ("stage1", "stage2", "stage3", "interactions"),
                           lambda m: export_policy(m, config, out), f"train {config.method}",
                           config.mediator.ask_on_termination, validate, config.val_every,
                           config.mediator.keep_unless_changed,
                           entropy_schedule(config.ppo, config.total_steps),
                           decide_every=config.mediator.decide_every)
    meta = {"config": asdict(config), **meta}
    _write_json(out / "training.json", meta)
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
            _write_json(val_path, validation)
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
            _write_json(curves_path, curves)
            _write_json(diag_path, diagnostics)
            _write_json(progress_path, {"steps": int(model.num_timesteps),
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


def export_policy(model, config: TrainMediatorConfig, out: Path) -> str:
    """Writes the run's policy as a self-describing checkpoint (asking_policy.pt, or
    never_policy.pt for Never) next to last.zip; returns the git sha recorded in it."""
    from when2ask_manip.mediator.checkpoint import save_asking_policy

    sha = git_sha()
    save_asking_policy(model.policy, out / RUN_FILES[config.method], asdict(config),
                       int(model.num_timesteps), sha)
    return sha


def export_run(out_dir: str | Path, config: TrainMediatorConfig | None = None) -> Path:
    """The self-describing policy of a run folder from its last.zip (for a run stopped before
    the end by code that wrote the policy only there); `config` defaults to the run's
    run_config.json."""
    from stable_baselines3 import PPO

    out = Path(out_dir)
    if config is None:
        config = config_from_dict(TrainMediatorConfig,
                                  json.loads((out / "run_config.json").read_text()))
    export_policy(PPO.load(out / "last.zip", device="cpu"), config, out)
    return out / RUN_FILES[config.method]


def _write_json(path: Path, payload: object) -> None:
    from when2ask_manip.specs import write_json_atomic

    write_json_atomic(path, payload)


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
