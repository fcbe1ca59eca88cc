"""Skill training: a DAgger warm start from the scripted expert, a behaviour-cloning polish on
all its data, then recurrent PPO; resumable."""

from __future__ import annotations

import math
import shutil
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch

from when2ask_manip.atomic import write_json_atomic
from when2ask_manip.config_args import check_fields, setting
from when2ask_manip.engine import EngineConfig
from when2ask_manip.paths import git_sha
from when2ask_manip.skills.checkpoint import (
    build_policy,
    load_skill_policy,
    save_skill,
    skill_payload,
    widen_actions,
)
from when2ask_manip.skills.dagger_data import load_dagger_data, round_data_path, save_round_data
from when2ask_manip.skills.pool_vec_env import PoolSkillVecEnv
from when2ask_manip.skills.ppo import (
    PPOConfig,
    bc_updates,
    columns,
    discounted_returns,
    ppo_update,
    refresh_states,
)
from when2ask_manip.skills.privileged_critic import PrivilegedCritic
from when2ask_manip.skills.rollout import Collector, Rollout
from when2ask_manip.skills.skill_env import NAV_STOP_DIM, SkillEnvConfig
from when2ask_manip.skills.train_eval import test_due, test_now

# TrainSkillConfig's fields that no flag sets: a skill trains on the training specs.
DERIVED = ("env.split",)
# The spellings train-skill had before its engine was one config; they still parse.
ALIASES = {"--engine-workers": "engine.workers", "--engine-backend": "engine.worker_backend",
           "--threads": "engine.torch_threads", "--no-subprocess": ("engine.workers", 0)}


@dataclass(frozen=True)
class TrainSkillConfig:
    """One training run of one skill."""

    # the skill's training environment (SkillEnvConfig: the skill, its rendered depth side,
    # start distribution, rewards, DAgger labels), on the training specs
    env: SkillEnvConfig = SkillEnvConfig()
    out_dir: str = "runs/skill"  # last.pt, metrics.json, TensorBoard logs
    seed: int = setting(0, low=0)  # environment and torch seed
    # the engine's worker pool that collects: 4 envs stepped together (the data depends on
    # their number alone, not on the workers holding them; 0 workers: in this process;
    # worker_backend "ray": Ray actors on a cluster, docs/scale.md), torch threads here
    engine: EngineConfig = EngineConfig(num_envs=4)
    input_size: int = setting(32, low=1)  # policy depth input side (32: ~3.5x the training rate of
    # 64 on CPU)
    base_planes: int = setting(32, low=1)  # ResNet18 width (Habitat: 32)
    hidden_size: int = setting(512, low=1)  # LSTM width
    fine_scale: float = setting(0.0, low=0)  # > 0: also feed tanh(fine_scale * x) of the
    # sub-goal-relative sensors
    warm_start_steps: int = setting(20_000, low=0)  # env steps of DAgger data (0: PPO from scratch)
    init_from: str = ""  # start from this skill checkpoint's weights (e.g. a shipped one)
    dagger_rounds: int = setting(4, low=0)  # expert share per round: s, s/2, s/4, ... then 0 in the
    # last
    expert_share: float = setting(1.0, low=0, high=1)  # s: the first DAgger round's share of
    # expert-acted episodes
    bc_updates: int = setting(300, low=0)  # behaviour-cloning gradient steps after each round
    bc_lr: float = setting(5e-4, low=0)  # Adam learning rate of the warm start
    bc_batch_columns: int = setting(8, low=1)  # sequences per behaviour-cloning minibatch
    polish_updates: int = setting(0, low=0)  # BC steps on all DAgger data after the last round, lr
    # cosine to 0
    stop_weight: float = setting(20.0, low=0)  # Navigate: loss weight of the rare "stop" labels
    rollout_steps: int = setting(64, low=1)  # sequence length (per env) of collection and BPTT
    ppo_steps: int = setting(20_000, low=0)  # env steps of PPO after the warm start
    ppo_lr: float = setting(1e-4, low=0)  # Adam learning rate of PPO
    ppo_epochs: int = setting(4, low=1)  # PPO passes per rollout
    bc_coef: float = setting(0.0, low=0)  # keep an imitation term in PPO (0: pure PPO)
    ppo_log_std: float | None = None  # log sigma of the actions when PPO starts (None: keep)
    privileged_critic: bool = False  # PPO's value from the privileged state (asymmetric critic)
    critic_lr: float = setting(3e-4, low=0)  # Adam learning rate of the privileged critic
    critic_warmup_steps: int = setting(0, low=0)  # PPO env steps at its start in which only the
    # critic learns
    eval_every: int = setting(0, low=0)  # env steps between held-out test evaluations (0: none)
    eval_episodes: int = setting(50, low=1)  # test episodes per evaluation (episode k: reset seed
    # k)
    time_budget_s: float = setting(0.0, low=0)  # stop after this much training wall time (0: no
    # limit)
    checkpoint_every_s: float = setting(180.0, low=0)  # seconds between atomic checkpoints
    resume: bool = False  # continue from out_dir/last.pt

    def __post_init__(self) -> None:
        check_fields(self)  # types and bounds (the env's own checks ran as it was made)
        if self.engine.groups != 1:  # the skill collector steps every env each step
            raise ValueError(f"engine.groups={self.engine.groups!r} is not allowed for a skill's "
                             "training: its collector steps all its envs together (use 1)")
        if self.env.split != "train":  # models are chosen on the training specs only
            raise ValueError(f"env.split={self.env.split!r} is not allowed: a skill trains on "
                             "the training specs (eval-skill --split test evaluates it)")
        if self.polish_updates and not self.warm_start_steps:
            raise ValueError(f"polish_updates={self.polish_updates} needs DAgger data to polish "
                             "on: set warm_start_steps > 0 or polish_updates=0")
        if self.init_from and not Path(self.init_from).is_file():
            raise FileNotFoundError(f"init_from={self.init_from!r}: no such checkpoint file")
        if self.critic_warmup_steps and not self.privileged_critic:
            raise ValueError(f"critic_warmup_steps={self.critic_warmup_steps} warms up the "
                             "privileged critic: set privileged_critic=True or 0 steps")
        if self.depth_size % self.input_size:
            raise ValueError(f"depth_size={self.depth_size} must be a multiple of "
                             f"input_size={self.input_size}")

    @property
    def skill(self) -> str:
        """The skill trained (env.skill)."""
        return self.env.skill

    @property
    def depth_size(self) -> int:
        """The rendered depth side (env.depth_size), pooled to input_size by the policy."""
        return self.env.depth_size


_ARCH_FLAGS = ("input_size", "base_planes", "hidden_size", "fine_scale")  # policy kwargs = flags
class _Run:
    """Mutable training state that a checkpoint captures."""

    def __init__(self, cfg: TrainSkillConfig) -> None:
        self.cfg = cfg
        self.out = Path(cfg.out_dir)
        torch.manual_seed(cfg.seed)
        self.policy = build_policy(cfg.skill, cfg.env.definitions, input_size=cfg.input_size,
                                   base_planes=cfg.base_planes, hidden_size=cfg.hidden_size,
                                   fine_scale=cfg.fine_scale)
        self.phase, self.round, self.steps, self.ppo_steps, self.wall = "dagger", 0, 0, 0, 0.0
        self.polish_done = 0
        self.tested_at = -1  # env steps at the last held-out test evaluation (-1: none yet)
        self.history: list[dict] = []
        self.opt = torch.optim.Adam(self.policy.parameters(), lr=cfg.bc_lr)
        # Fresh for PPO whatever the warm start or --init-from: it sees the privileged state,
        # which no checkpoint of a learned skill carries.
        self.critic = PrivilegedCritic() if cfg.privileged_critic else None
        self.critic_opt = None if self.critic is None else \
            torch.optim.Adam(self.critic.parameters(), lr=cfg.critic_lr)
        if cfg.warm_start_steps == 0:
            self._enter_ppo()

    def load_init(self, path: Path) -> None:
        """The weights of another run's checkpoint (int8 and fp16 ones are dequantized), so
        that DAgger or PPO can go on from a shipped skill whose training folder is gone; a
        fresh run's starting point only (a resumed one takes its own last.pt)."""
        source, payload = load_skill_policy(path)
        if payload["skill"] != self.cfg.skill:
            raise ValueError(f"init_from={str(path)!r} is a {payload['skill']} checkpoint, "
                             f"not {self.cfg.skill}")
        theirs, ours = source.kwargs, self.policy.kwargs
        wrong = {k: (ours[k], theirs.get(k)) for k in _ARCH_FLAGS if theirs.get(k) != ours[k]}
        if wrong:
            raise ValueError(f"init_from={str(path)!r} has another architecture; set "
                             + ", ".join(f"{k}={v[1]!r} (not {v[0]!r})"
                                         for k, v in wrong.items()))
        fixed = {k: theirs.get(k) for k in ours if k not in (*_ARCH_FLAGS, "log_std_init",
                                                              "action_dim")
                 and theirs.get(k) != ours[k]}
        if fixed:  # sizes no flag sets: a checkpoint that train_skill cannot have written
            raise ValueError(f"init_from={str(path)!r} has {fixed}, which train_skill.py does "
                             "not build")
        weights = source.state_dict()
        if theirs["action_dim"] != ours["action_dim"]:
            weights = widen_actions(weights, self.cfg.skill, theirs["action_dim"],
                                    ours["action_dim"], self.policy.state_dict())
        self.policy.load_state_dict(weights)

    def _enter_ppo(self) -> None:
        self.phase = "ppo"
        self.opt = torch.optim.Adam(self.policy.parameters(), lr=self.cfg.ppo_lr)

    def _end_warm_start(self) -> None:
        """After the last round: polish if asked (same Adam), else PPO."""
        if self.polish_done < self.cfg.polish_updates:
            self.phase = "polish"
        else:
            self._enter_ppo()

    def save(self) -> None:
        extra = {"optimizer": self.opt.state_dict(), "phase": self.phase, "round": self.round,
                 "ppo_steps_done": self.ppo_steps, "polish_done": self.polish_done,
                 "wall_s": self.wall, "history": self.history, "tested_at": self.tested_at}
        if self.critic is not None:
            extra["critic"] = {"kwargs": dict(self.critic.kwargs),
                               "state_dict": self.critic.state_dict(),
                               "optimizer": self.critic_opt.state_dict()}
        save_skill(self.out / "last.pt", skill_payload(
            self.policy, self.cfg.skill, asdict(self.cfg), self.steps, git_sha(), extra=extra))
        write_json_atomic(self.out / "metrics.json", {"config": asdict(self.cfg),
                                                      "steps": self.steps, "wall_s": self.wall,
                                                      "phase": self.phase,
                                                      "history": self.history})

    def save_warm_start(self) -> None:
        """last.pt, and a copy of the policy as the warm start left it, before any PPO (for the
        ablation and for shipping)."""
        self.save()
        shutil.copyfile(self.out / "last.pt", self.out / "warm_start.pt")

    def save_phase_end(self) -> None:
        """last.pt at the end of a round or of the polish; warm_start.pt too once the warm
        start is over (the phase has moved on to PPO)."""
        if self.phase == "ppo":
            self.save_warm_start()
        else:
            self.save()

    def save_round(self) -> None:
        """The policy after a DAgger round, fp16, without the optimizer (rounds/round_KK.pt):
        a round's policy can be worse than an earlier one's, so each stays selectable."""
        path = self.out / "rounds" / f"round_{self.round:02d}.pt"
        path.parent.mkdir(exist_ok=True)
        save_skill(path, skill_payload(self.policy, self.cfg.skill, asdict(self.cfg), self.steps,
                                       git_sha(), weights="fp16", extra={"round": self.round,
                                                                         "wall_s": self.wall}))

    def load(self) -> None:
        p = torch.load(self.out / "last.pt", map_location="cpu", weights_only=True)
        self.policy.load_state_dict(p["state_dict"])
        self.phase, self.round = p["phase"], p["round"]
        self.steps, self.ppo_steps, self.wall = p["step"], p["ppo_steps_done"], p["wall_s"]
        self.history = p["history"]
        self.polish_done = p.get("polish_done", 0)  # 0 in runs that predate the polish
        self.tested_at = p.get("tested_at", -1)
        if self.critic is not None and "critic" in p:  # absent: a run without one, going on
            self.critic.load_state_dict(p["critic"]["state_dict"])
            self.critic_opt.load_state_dict(p["critic"]["optimizer"])
        if self.phase in ("ppo", "done") and self.ppo_steps == 0 and self.cfg.warm_start_steps and (
                self.round < self.cfg.dagger_rounds or self.polish_done < self.cfg.polish_updates):
            # Resumed with more --dagger-rounds or --polish-updates before any PPO step: the
            # warm start goes on (fresh behaviour-cloning Adam: the saved one is PPO's, unused).
            self.phase = "dagger" if self.round < self.cfg.dagger_rounds else "polish"
        else:
            if self.phase in ("ppo", "done"):
                self._enter_ppo()
            self.opt.load_state_dict(p["optimizer"])
            if self.phase == "ppo":  # the saved state carries its lr; a new --ppo-lr wins
                for group in self.opt.param_groups:
                    group["lr"] = self.cfg.ppo_lr


_POLISH_CHUNK = 100  # polish updates per log entry and learning-rate step


def _vec_env(cfg: TrainSkillConfig, seed: int) -> PoolSkillVecEnv:
    """The training envs on the engine's worker pool (depth pooled in the workers)."""
    e = cfg.engine
    return PoolSkillVecEnv(cfg.env, e.num_envs, cfg.input_size, workers=e.workers, seed=seed,
                           backend=e.worker_backend, ray_address=e.ray_address,
                           worker_threads=e.worker_threads)


def train_skill(cfg: TrainSkillConfig) -> dict:
    """Trains (or resumes) one skill; returns the final metrics. Writes out_dir/last.pt every
    checkpoint_every_s seconds and at every phase boundary."""
    from torch.utils.tensorboard import SummaryWriter
    from tqdm import tqdm

    torch.set_num_threads(cfg.engine.torch_threads)
    run = _Run(cfg)
    run.out.mkdir(parents=True, exist_ok=True)
    if cfg.resume and (run.out / "last.pt").exists():
        run.load()
    elif not cfg.resume and (run.out / "last.pt").exists():
        raise FileExistsError(f"{run.out / 'last.pt'} exists: pass --resume to continue it or "
                              "choose another --out-dir")
    elif cfg.init_from:
        run.load_init(Path(cfg.init_from))
    writer = SummaryWriter(str(run.out / "tb"))
    vec = _vec_env(cfg, seed=cfg.seed * 7919 + run.steps)
    collector = Collector(vec, run.policy, run.critic)
    rng = np.random.default_rng(cfg.seed + run.steps)
    total = cfg.warm_start_steps + cfg.ppo_steps
    bar = tqdm(total=total, initial=min(run.steps, total), desc=f"train {cfg.skill}",
               unit="step", dynamic_ncols=True)
    t_last_ckpt = time.time()
    t0, wall0 = time.time(), run.wall
    chunk = cfg.rollout_steps * cfg.engine.num_envs
    stop_dim = NAV_STOP_DIM if cfg.skill == "navigate" else None

    def out_of_time() -> bool:
        run.wall = wall0 + time.time() - t0
        return bool(cfg.time_budget_s) and run.wall >= cfg.time_budget_s

    def log(entry: dict) -> None:
        out_of_time()
        entry = {"steps": run.steps, "wall_s": round(run.wall, 1), **entry}
        run.history.append(entry)
        for k, v in entry.items():
            if isinstance(v, (int, float)) and k != "steps":
                writer.add_scalar(f"{cfg.skill}/{k}", v, run.steps)
        bar.set_postfix({k: v for k, v in entry.items()
                         if k in ("success", "bc_loss", "round", "updates")})

    try:
        # ---- DAgger warm start: the expert labels every step; who acts moves to the policy.
        per_round = max(chunk, cfg.warm_start_steps // max(1, cfg.dagger_rounds))
        while run.phase == "dagger" and not out_of_time():
            if test_due(cfg, run):
                test_now(cfg, run, log)
            k = run.round
            expert_prob = 0.0 if k == cfg.dagger_rounds - 1 else cfg.expert_share * 0.5**k
            # A round draws from (seed, round) alone, envs and minibatches: a round interrupted
            # before its checkpoint and resumed collects and fits exactly what it would have.
            round_rng = np.random.default_rng([cfg.seed, k])
            collector.restart(int(round_rng.integers(2**31)))
            rollouts: list[Rollout] = []
            for _ in range(max(1, per_round // chunk)):
                rollouts.append(collector.collect(cfg.rollout_steps, expert_prob=expert_prob,
                                                  want_labels=True, deterministic=True,
                                                  rng=round_rng))
                run.steps += chunk
                bar.update(chunk)
            new = columns(rollouts)
            new["returns"] = np.concatenate(discounted_returns(rollouts, 0.99), 1)
            save_round_data(round_data_path(run.out, k), new)
            data = load_dagger_data(run.out, k + 1)
            succ = [s for r in rollouts for s in r.episode_success]
            refresh_states(run.policy, data, cfg.engine.num_envs)
            stats = bc_updates(run.policy, run.opt, data, data["returns"], cfg.bc_updates,
                               cfg.bc_batch_columns, round_rng, rare_dim=stop_dim,
                               rare_weight=cfg.stop_weight)
            log({"phase": "dagger", "round": k, "expert_prob": expert_prob,
                 "success": float(np.mean(succ)) if succ else 0.0, "episodes": len(succ),
                 "columns": int(data["starts"].shape[1]), **stats})
            run.save_round()
            run.round += 1
            run.polish_done = 0  # a polish belongs after the last round: a new round redoes it
            if run.round >= cfg.dagger_rounds:
                run._end_warm_start()
            run.save_phase_end()
            t_last_ckpt = time.time()
        # ---- Polish: the rounds' constant learning rate leaves the fit noisy (a round's policy
        # swings in success while its loss stays flat); decaying it on all the data settles it.
        if run.phase == "polish":
            data = load_dagger_data(run.out, run.round)
            # Its own minibatch draws, from --seed alone: the same polish of the same data
            # whatever came before (a resumed polish draws afresh).
            polish_rng = np.random.default_rng(cfg.seed if run.polish_done == 0
                                               else [cfg.seed, run.polish_done])
            refreshed = -1
            while run.polish_done < cfg.polish_updates and not out_of_time():
                if run.polish_done // 500 != refreshed:  # states drift as the policy changes
                    refresh_states(run.policy, data, cfg.engine.num_envs)
                    refreshed = run.polish_done // 500
                lr = cfg.bc_lr * 0.5 * (1 + math.cos(math.pi * run.polish_done
                                                     / cfg.polish_updates))
                for group in run.opt.param_groups:
                    group["lr"] = lr
                n = min(_POLISH_CHUNK, cfg.polish_updates - run.polish_done)
                stats = bc_updates(run.policy, run.opt, data, data["returns"], n,
                                   cfg.bc_batch_columns, polish_rng, rare_dim=stop_dim,
                                   rare_weight=cfg.stop_weight)
                run.polish_done += n
                log({"phase": "polish", "updates": run.polish_done, "lr": lr, **stats})
                if time.time() - t_last_ckpt >= cfg.checkpoint_every_s:
                    run.save()
                    t_last_ckpt = time.time()
            if run.polish_done >= cfg.polish_updates:
                run._enter_ppo()
                if cfg.eval_every:
                    test_now(cfg, run, log, phase="polish")  # the polished policy, same steps
            run.save_phase_end()
            t_last_ckpt = time.time()
        # ---- PPO.
        ppo_cfg = PPOConfig(lr=cfg.ppo_lr, epochs=cfg.ppo_epochs, bc_coef=cfg.bc_coef,
                            minibatches=min(2, cfg.engine.num_envs))
        if run.phase == "ppo" and run.ppo_steps == 0 and cfg.ppo_log_std is not None:
            # Behaviour cloning fits the mean only, so sigma is still its initial value; at
            # sigma 0.2 the shipped Pick's sampled rollouts succeed in 0-10 % of episodes
            # against 65 % deterministic, and PPO gets almost no success to learn from.
            with torch.no_grad():
                run.policy.log_std.fill_(cfg.ppo_log_std)
        while run.phase == "ppo" and run.ppo_steps < cfg.ppo_steps and not out_of_time():
            if test_due(cfg, run):
                test_now(cfg, run, log)
            rollout = collector.collect(cfg.rollout_steps, want_labels=cfg.bc_coef > 0, rng=rng)
            warming = run.ppo_steps < cfg.critic_warmup_steps
            stats = ppo_update(run.policy, run.opt, rollout, collector.bootstrap_value(),
                               ppo_cfg, rng, run.critic, run.critic_opt,
                               update_actor=not warming)
            run.steps += chunk
            run.ppo_steps += chunk
            bar.update(chunk)
            succ = rollout.episode_success
            log({"phase": "ppo", "critic_warmup": warming,
                 "success": float(np.mean(succ)) if succ else None,
                 "episodes": len(succ), "return": float(np.mean(rollout.episode_returns))
                 if succ else None, **stats})
            if time.time() - t_last_ckpt >= cfg.checkpoint_every_s:
                run.save()
                t_last_ckpt = time.time()
        if cfg.eval_every and run.tested_at < run.steps:
            test_now(cfg, run, log)  # the curve ends at the policy this run stops with
        if run.phase == "ppo" and run.ppo_steps >= cfg.ppo_steps:
            run.phase = "done"
        out_of_time()
        run.save()
    finally:
        bar.close()
        writer.close()
        vec.close()
    return {"skill": cfg.skill, "steps": run.steps, "wall_s": round(run.wall, 1),
            "phase": run.phase, "checkpoint": str(run.out / "last.pt")}
