"""IRRL on the residual circle crossing: learning curves and the final 500-case evaluation against the SFM base.

    python experiments/irrl_crowd.py --human-policy sfm --seed 0 --episodes 3000 --out results/irrl
    python experiments/irrl_crowd.py --summarize results/irrl      # table + learning-curve PNG of all runs

Each run trains IRRL ("GNNPolicy") on ``ResidualActionWrapper(CrowdNavEnv(human_policy, robot_visible=True),
SocialForcePolicy())`` from a zero residual (so it starts exactly at the base), evaluates the deterministic
policy on test cases 0-99 every ``--eval-every`` training episodes (the paper's curves: 100 episodes every
100), and on all 500 CrowdNav test cases at the end. Training episodes are drawn from the environment's own
seeded generator, never from the test cases. One thread per run; results go to ``<out>/<model>_seed<k>.json``.
"""

from __future__ import annotations

import argparse
import copy
import glob
import json
import os
import time
from typing import Any

import numpy as np
import torch as th
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.monitor import Monitor

from sb3_irrl import IRRL
from sb3_irrl.controllers import SocialForcePolicy
from sb3_irrl.envs import CrowdNavEnv
from sb3_irrl.evaluation import evaluate_navigation
from sb3_irrl.wrappers import ResidualActionWrapper


def make_env(
    human_policy: str, residual_scale: float | None, n_humans: int = 5, timeout_terminates: bool = False
) -> ResidualActionWrapper:
    env = CrowdNavEnv(
        human_policy=human_policy,  # type: ignore[arg-type]
        robot_visible=True,
        n_humans=n_humans,
        timeout_terminates=timeout_terminates,
    )
    return ResidualActionWrapper(env, SocialForcePolicy(), residual_scale=residual_scale)


class EpisodeDecay:
    """A learning rate decayed linearly to 0 over the *episode* budget: ``initial * (1 - episodes / budget)``.

    SB3's own schedules see the fraction of the step budget left, which the off-policy loop recomputes from
    ``total_timesteps`` before every update (so setting ``_current_progress_remaining`` from a callback has no
    effect); this schedule ignores SB3's progress and reads the fraction of episodes left, set by
    :class:`EpisodeEvaluation`.
    """

    def __init__(self, initial: float, progress: dict[str, float]):
        self.initial = initial
        self.progress = progress

    def __call__(self, _sb3_progress_remaining: float) -> float:
        return self.initial * self.progress["remaining"]


class EpisodeEvaluation(BaseCallback):
    """Evaluate every ``eval_every`` training episodes and stop after ``n_episodes``."""

    def __init__(
        self,
        eval_env: Any,
        n_episodes: int,
        eval_every: int,
        eval_cases: int,
        log: list[dict[str, Any]],
        episode_progress: dict[str, float] | None = None,
        val_cases: int = 0,
    ):
        super().__init__()
        self.val_cases = val_cases
        self.best_val: tuple[float, float] = (-np.inf, -np.inf)
        self.best_state: dict[str, Any] | None = None
        self.best_episodes = 0
        self.episode_progress = episode_progress
        self.eval_env = eval_env
        self.n_episodes = n_episodes
        self.eval_every = eval_every
        self.eval_cases = eval_cases
        self.log = log
        self.episodes = 0
        self.train_outcomes: list[float] = []
        self.start = time.perf_counter()
        self.probe_obs: dict[str, th.Tensor] | None = None

    def crowd_attention(self) -> dict[str, float]:
        """Mean weight the actor's and the critic's GATv2 put on the pedestrians (1 - self-loop) on fixed states."""
        if self.probe_obs is None:
            probe: list[dict[str, np.ndarray]] = []
            for case in range(20):  # validation cases 0-19 driven by the base (zero residual), every 4th state
                obs, _ = self.eval_env.reset(options={"case": case, "phase": "val"})
                for step in range(16):
                    if step % 4 == 3:
                        probe.append(obs)
                    obs, _, terminated, truncated, _ = self.eval_env.step(np.zeros(2, dtype=np.float32))
                    if terminated or truncated:
                        break
            self.probe_obs = {k: th.as_tensor(np.stack([o[k] for o in probe])) for k in probe[0]}
        out = {}
        for name in ("actor", "critic"):
            extractor = getattr(getattr(self.model, name), "features_extractor", None)
            if hasattr(extractor, "robot_attention"):
                alpha = extractor.robot_attention(self.probe_obs)  # type: ignore[union-attr]
                out[f"{name}_crowd_attention"] = float(1.0 - alpha[:, 0].mean())
        return out

    def evaluate(self) -> None:
        metrics = evaluate_navigation(self.model, self.eval_env, n_episodes=self.eval_cases).as_dict()
        recent = self.train_outcomes[-self.eval_every :]
        entry = {
            "episodes": self.episodes,
            "steps": self.num_timesteps,
            "wall_s": time.perf_counter() - self.start,
            "train_success": float(np.mean(recent)) if recent else float("nan"),
            "critic_lr": float(self.model.critic.optimizer.param_groups[0]["lr"]),
            "actor_lr": float(self.model.actor.optimizer.param_groups[0]["lr"]),
            **metrics,
            **self.crowd_attention(),
        }
        if self.val_cases:
            # model selection on CrowdNav's validation cases (disjoint from the test cases)
            val = evaluate_navigation(self.model, self.eval_env, n_episodes=self.val_cases, phase="val").as_dict()
            entry["val_success_rate"], entry["val_return"] = val["success_rate"], val["return"]
            if (val["success_rate"], val["return"]) > self.best_val:
                self.best_val = (val["success_rate"], val["return"])
                self.best_state = copy.deepcopy(self.model.policy.state_dict())
                self.best_episodes = self.episodes
        self.log.append(entry)
        print(
            f"ep {self.episodes:6d} steps {self.num_timesteps:8d} success {metrics['success_rate']:.3f} "
            f"collision {metrics['collision_rate']:.3f} time {metrics['nav_time']:.2f} return {metrics['return']:.3f} "
            f"(train success {entry['train_success']:.3f}, {entry['wall_s']:.0f} s) crowd attention actor "
            f"{entry.get('actor_crowd_attention', np.nan):.3f} critic {entry.get('critic_crowd_attention', np.nan):.3f}",
            flush=True,
        )

    def _on_training_start(self) -> None:
        self.evaluate()

    def _on_step(self) -> bool:
        if self.episode_progress is not None:
            self.episode_progress["remaining"] = max(1.0 - self.episodes / self.n_episodes, 0.0)
        for done, info in zip(self.locals["dones"], self.locals["infos"]):
            if done:
                self.episodes += 1
                self.train_outcomes.append(float(info.get("is_success", False)))
                if self.episodes % self.eval_every == 0:
                    self.evaluate()
        return self.episodes < self.n_episodes


def run(args: argparse.Namespace) -> dict[str, Any]:
    th.set_num_threads(1)
    env = Monitor(make_env(args.human_policy, args.residual_scale, args.n_humans, args.timeout_terminates))
    eval_env = make_env(args.human_policy, args.residual_scale, args.n_humans)
    hyperparams: dict[str, Any] = json.loads(args.hyperparams) if args.hyperparams else {}
    kwargs = dict(hyperparams)
    progress = {"remaining": 1.0}
    if args.linear_decay:
        # both learning rates decay linearly to zero over the episode budget
        for key in ("learning_rate", "actor_learning_rate"):
            if key in kwargs:
                kwargs[key] = EpisodeDecay(float(kwargs[key]), progress)
    model = IRRL("GNNPolicy", env, seed=args.seed, verbose=0, **kwargs)
    log: list[dict[str, Any]] = []
    callback = EpisodeEvaluation(
        eval_env, args.episodes, args.eval_every, args.eval_cases, log, progress if args.linear_decay else None, args.val_cases
    )
    start = time.perf_counter()
    model.learn(total_timesteps=10**9, callback=callback)
    train_s = time.perf_counter() - start
    final = evaluate_navigation(model, eval_env, n_episodes=500).as_dict()
    os.makedirs(args.out, exist_ok=True)
    stem = os.path.join(args.out, f"{args.human_policy}_seed{args.seed}")
    model.save(stem + "_model.zip")
    best: dict[str, Any] | None = None
    if callback.best_state is not None:
        model.policy.load_state_dict(callback.best_state)
        best = {"episodes": callback.best_episodes, **evaluate_navigation(model, eval_env, n_episodes=500).as_dict()}
        model.save(stem + "_best_model.zip")
    base_env = CrowdNavEnv(human_policy=args.human_policy, n_humans=args.n_humans)  # type: ignore[arg-type]
    base = evaluate_navigation(SocialForcePolicy(), base_env, n_episodes=500).as_dict()
    result = {
        "method": "irrl",
        "human_policy": args.human_policy,
        "n_humans": args.n_humans,
        "seed": args.seed,
        "episodes": callback.episodes,
        "steps": model.num_timesteps,
        "train_s": train_s,
        "residual_scale": args.residual_scale,
        "hyperparams": hyperparams,
        "linear_decay": args.linear_decay,
        "timeout_terminates": args.timeout_terminates,
        "curve": log,
        "final": final,
        "best_val": best,
        "val_cases": args.val_cases,
        "base": base,
    }
    os.makedirs(args.out, exist_ok=True)
    path = os.path.join(args.out, f"{args.human_policy}_seed{args.seed}.json")
    with open(path, "w") as file:
        json.dump(result, file, indent=1)
    if best is not None:
        print("best on validation", json.dumps(best))
    print("final", json.dumps(final), "\nbase ", json.dumps(base), f"\nwrote {path}")
    return result


def summarize(folder: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    runs = []
    for path in sorted(glob.glob(os.path.join(folder, "*_seed*.json"))):
        with open(path) as file:
            runs.append(json.load(file))
    keys = ["success_rate", "collision_rate", "timeout_rate", "nav_time", "return"]
    lines = ["| pedestrians | policy | seeds | episodes | " + " | ".join(keys) + " |", "|" + "---|" * (4 + len(keys))]
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    for human_policy in ("sfm", "orca"):
        group = [r for r in runs if r["human_policy"] == human_policy]
        if not group:
            continue
        choices: list[tuple[str, Any]] = [("SFM (base)", lambda r: r["base"]), ("IRRL, final model", lambda r: r["final"])]
        if all(r.get("best_val") for r in group):
            choices.append(("IRRL, best on validation", lambda r: r["best_val"]))
        for label, pick in choices:
            values = {k: [pick(r)[k] for r in group] for k in keys}
            cells = [f"{np.mean(v):.3f} ± {np.std(v):.3f}" for v in values.values()]
            episodes = "-" if label.startswith("SFM") else str(group[0]["episodes"])
            lines.append(f"| {human_policy.upper()} | {label} | {len(group)} | {episodes} | " + " | ".join(cells) + " |")
        for axis, key in zip(axes, ("return", "success_rate")):
            curves = np.array([[e[key] for e in r["curve"]] for r in group])
            episodes = np.array([e["episodes"] for e in group[0]["curve"]])
            mean, std = curves.mean(0), curves.std(0)
            (line,) = axis.plot(episodes, mean, label=f"IRRL, {human_policy.upper()} pedestrians")
            axis.fill_between(episodes, mean - std, mean + std, alpha=0.2, color=line.get_color())
            axis.axhline(
                np.mean([r["base"][key] for r in group]),
                linestyle="--",
                color=line.get_color(),
                label=f"SFM base, {human_policy.upper()} pedestrians",
            )
    for axis, key in zip(axes, ("return", "success rate")):
        axis.set_xlabel("training episodes")
        axis.set_ylabel(f"{key} (100 test cases)")
        axis.legend(fontsize=8)
        axis.grid(alpha=0.3)
    fig.tight_layout()
    png = os.path.join(folder, "irrl_learning_curves.png")
    fig.savefig(png, dpi=120)
    table = "\n".join(lines)
    with open(os.path.join(folder, "irrl_table.md"), "w") as file:
        file.write(table + "\n")
    print(table)
    print(f"wrote {png}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--human-policy", choices=["sfm", "orca"], default="sfm")
    parser.add_argument("--n-humans", type=int, default=5)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--episodes", type=int, default=3000)
    parser.add_argument("--eval-every", type=int, default=250)
    parser.add_argument("--eval-cases", type=int, default=100)
    parser.add_argument("--residual-scale", type=float, default=None)
    parser.add_argument("--hyperparams", default="", help="JSON dict of IRRL constructor arguments")
    parser.add_argument(
        "--val-cases", type=int, default=0, help="also evaluate on this many validation cases and keep the best model"
    )
    parser.add_argument("--linear-decay", action="store_true", help="decay both learning rates linearly to 0")
    parser.add_argument(
        "--timeout-terminates", action="store_true", help="train with time-outs as terminal (CrowdNav's done), not truncation"
    )
    parser.add_argument("--out", default="results/irrl")
    parser.add_argument("--summarize", metavar="FOLDER", help="summarise the runs in FOLDER instead of training")
    args = parser.parse_args()
    if args.summarize:
        summarize(args.summarize)
    else:
        run(args)


if __name__ == "__main__":
    main()
