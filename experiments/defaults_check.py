"""IRRL at every default, exactly as the one-line example reads, on the residual circle crossing.

    IRRL("GNNPolicy", ResidualActionWrapper(CrowdNavEnv(human_policy=p), SocialForcePolicy())).learn(N)

For each pedestrian model and seed: train with the default arguments for ``--steps`` environment steps, evaluate
the deterministic (deployed) policy on the first ``--curve-cases`` CrowdNav test cases every ``--every`` training
episodes, then the *final* model (no selection) on all ``--final-cases`` test cases. One JSON file per run;
``--summarize`` prints the table against the SFM base and draws every seed's learning curve.

    python experiments/defaults_check.py --human-policy sfm orca --seeds 0 1 2 3 4 --jobs 2 --out results/defaults
    python experiments/defaults_check.py --summarize results/defaults
"""

from __future__ import annotations

import argparse
import json
import os
import time
from concurrent.futures import ProcessPoolExecutor
from typing import Any


def _metrics(result: Any) -> dict[str, float]:
    return {
        "success": result.success_rate,
        "collision": result.collision_rate,
        "timeout": result.timeout_rate,
        "time": result.nav_time,
        "return": result.return_,
    }


def run_one(human_policy: str, seed: int, steps: int, every: int, curve_cases: int, final_cases: int, out: str) -> str:
    import torch
    from stable_baselines3.common.callbacks import BaseCallback

    from sb3_irrl import IRRL
    from sb3_irrl.controllers import SocialForcePolicy
    from sb3_irrl.envs import CrowdNavEnv
    from sb3_irrl.evaluation import evaluate_navigation
    from sb3_irrl.wrappers import ResidualActionWrapper

    torch.set_num_threads(1)
    path = os.path.join(out, f"{human_policy}_seed{seed}.json")
    if os.path.exists(path):
        return path

    def make_env() -> Any:
        return ResidualActionWrapper(CrowdNavEnv(human_policy=human_policy), SocialForcePolicy())

    model = IRRL("GNNPolicy", make_env(), seed=seed)  # the line under test: every argument at its default
    eval_env = make_env()
    curve: list[dict[str, Any]] = []
    started = time.perf_counter()

    def point(episode: int) -> None:
        metrics = _metrics(evaluate_navigation(model, eval_env, curve_cases))
        model.policy.set_training_mode(True)
        curve.append({"episode": episode, "steps": model.num_timesteps, **metrics})
        print(f"[{human_policy}/seed{seed}] episode {episode:5d} success {metrics['success']:.2f}", flush=True)

    class Curve(BaseCallback):
        episodes = 0

        def _on_step(self) -> bool:
            if self.locals["dones"][0]:
                self.episodes += 1
                if self.episodes % every == 0:
                    point(self.episodes)
            return True

    point(0)
    callback = Curve()
    model.learn(steps, callback=callback)
    seconds = time.perf_counter() - started
    final = _metrics(evaluate_navigation(model, eval_env, final_cases))
    os.makedirs(out, exist_ok=True)
    model.save(os.path.join(out, f"{human_policy}_seed{seed}.zip"))
    record = {
        "human_policy": human_policy,
        "seed": seed,
        "steps": steps,
        "episodes": callback.episodes,
        "minutes": seconds / 60.0,
        "curve": curve,
        "final": final,
    }
    with open(path, "w") as handle:
        json.dump(record, handle, indent=1)
    return path


def base_metrics(human_policy: str, cases: int, env_kwargs: dict[str, Any] | None = None) -> dict[str, float]:
    from sb3_irrl.controllers import SocialForcePolicy
    from sb3_irrl.envs import CrowdNavEnv
    from sb3_irrl.evaluation import evaluate_navigation

    env = CrowdNavEnv(human_policy=human_policy, **(env_kwargs or {}))
    return _metrics(evaluate_navigation(SocialForcePolicy(), env, cases))


def _human_policy(record: dict[str, Any]) -> str:
    """The pedestrian model of a result file (files written before the rename call it ``pedestrians``)."""
    return str(record.get("human_policy", record.get("pedestrians")))


def summarize(folder: str, label: str = "IRRL defaults") -> None:
    import glob

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    runs = []
    for path in sorted(glob.glob(os.path.join(folder, "*_seed*.json"))):
        with open(path) as handle:
            runs.append(json.load(handle))
    peds = sorted({_human_policy(r) for r in runs})
    lines = ["| pedestrians | policy | seeds | success | collision | time [s] | return | per seed (success / collision) |"]
    lines.append("|---|---|---:|:-:|:-:|:-:|:-:|---|")
    fig, axes = plt.subplots(1, len(peds), figsize=(6 * len(peds), 4), squeeze=False)
    for ax, ped in zip(axes[0], peds, strict=True):
        chosen = sorted((r for r in runs if _human_policy(r) == ped), key=lambda r: r["seed"])
        env_kwargs = chosen[0].get("env_kwargs", {})  # the task of the runs (batched_seeds.py --env-kwargs)
        base = base_metrics(ped, 500, env_kwargs)
        curve_cases = 100
        base_curve = base_metrics(ped, curve_cases, env_kwargs)
        lines.append(
            f"| {ped} | SFM base | - | {base['success']:.3f} | {base['collision']:.3f} | {base['time']:.2f} | "
            f"{base['return']:.3f} | |"
        )
        finals = {k: np.array([r["final"][k] for r in chosen]) for k in ("success", "collision", "time", "return")}
        per_seed = ", ".join(f"{r['seed']}: {r['final']['success']:.3f} / {r['final']['collision']:.3f}" for r in chosen)
        lines.append(
            f"| {ped} | {label}, final model | {len(chosen)} | {finals['success'].mean():.3f} ± "
            f"{finals['success'].std():.3f} | {finals['collision'].mean():.3f} ± {finals['collision'].std():.3f} | "
            f"{finals['time'].mean():.2f} | {finals['return'].mean():.3f} | {per_seed} |"
        )
        for r in chosen:
            ax.plot([p["episode"] for p in r["curve"]], [p["success"] for p in r["curve"]], label=f"seed {r['seed']}")
        ax.axhline(base_curve["success"], color="k", linestyle="--", label="SFM base")
        ax.axhline(base_curve["success"] - 0.05, color="k", linestyle=":", linewidth=0.8, label="base - 0.05")
        ax.set_title(f"{label}, {ped.upper()} pedestrians (test cases 0-{curve_cases - 1})")
        ax.set_xlabel("training episode")
        ax.set_ylabel("success (deterministic policy)")
        ax.set_ylim(0.0, 1.02)
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(os.path.join(folder, "learning_curves.png"), dpi=120)
    table = "\n".join(lines)
    with open(os.path.join(folder, "table.md"), "w") as handle:
        handle.write(table + "\n")
    print(table)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--human-policy", nargs="+", default=["sfm", "orca"], choices=["sfm", "orca"])
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    parser.add_argument("--steps", type=int, default=30_000, help="learn(N): environment steps per run")
    parser.add_argument("--every", type=int, default=100, help="curve point every K training episodes")
    parser.add_argument("--curve-cases", type=int, default=100)
    parser.add_argument("--final-cases", type=int, default=500)
    parser.add_argument("--jobs", type=int, default=1)
    parser.add_argument("--out", default=os.path.join("results", "defaults"))
    parser.add_argument("--summarize", metavar="FOLDER", default=None)
    parser.add_argument("--label", default="IRRL defaults", help="the setting's name in the table and the figure")
    args = parser.parse_args()
    if args.summarize:
        summarize(args.summarize, args.label)
        return
    jobs = [(p, s) for s in args.seeds for p in args.human_policy]
    fixed = (args.steps, args.every, args.curve_cases, args.final_cases, args.out)
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        for path in pool.map(run_one, *zip(*[(p, s, *fixed) for p, s in jobs], strict=True)):
            print("wrote", path, flush=True)
    summarize(args.out, args.label)


if __name__ == "__main__":
    main()
