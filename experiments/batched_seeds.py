"""Many IRRL seeds in one process with :class:`~sb3_irrl.algorithms.irrl.BatchedIRRL`, each evaluated as a separate run.

Every seed is the design card's learner, ``IRRL("GNNPolicy", ResidualActionWrapper(CrowdNavEnv(human_policy=p),
SocialForcePolicy()), seed=s)``, all of them stepped in lockstep for ``--steps`` environment steps; then each seed is
exported as a standard IRRL ``.zip`` and its final deterministic policy (the averaged actor) is evaluated on the
first ``--final-cases`` CrowdNav test cases. ``--hyperparams`` (JSON) adds IRRL constructor arguments to every
seed (learning rates may be rl-zoo3's ``"lin_<v>"`` schedules); ``--every K`` draws each seed's learning curve
(the first 100 test cases every K of its training episodes). ``--env-kwargs`` (JSON ``CrowdNavEnv`` arguments)
runs the same learner on another task: square crossing, more pedestrians, randomized pedestrians.
``--residual-stats`` adds to every curve point what the residual policy looks like on a fixed set of states (the
states of the base's own trips through the first 10 test cases): the mean log-std of the online actor, the mean
of its deterministic residual along and across the base action (``[-1, 1]`` units; along < 0 slows the base
down) and the same along the base for the deployed (averaged) actor, and the temperature.
Writes one JSON per seed (``experiments/defaults_check.py``'s format, so ``defaults_check.py --summarize`` draws
the table and the curves), ``summary.json`` and ``table.md`` (per-seed rows, mean and standard deviation), and the
wall time beside the estimate for separate runs (one separate learner timed for ``--probe-steps`` steps in the
same process, times the number of seeds and steps).

    python experiments/batched_seeds.py --seeds 0-15 --steps 2000 --final-cases 100 --out experiments/results/batched
    python experiments/batched_seeds.py --human-policy sfm --seeds 0-3 --steps 30000 --final-cases 500 --every 100 \
        --hyperparams '{"critic_burn_in": 10000}' --out experiments/results/irrl_burn_in
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time
from typing import Any


def parse_seeds(text: str) -> list[int]:
    """``"0-15"``, ``"0,3,7"`` or a mix (``"0-3,8"``) to a list of seeds."""
    seeds: list[int] = []
    for part in text.split(","):
        if "-" in part:
            low, high = part.split("-")
            seeds.extend(range(int(low), int(high) + 1))
        elif part:
            seeds.append(int(part))
    return seeds


class ResidualStats:
    """
    What an IRRL crowd policy does on fixed states: the states of the base's own trips (zero residual) through the
    first 10 test cases of ``env``.

    :param env: a ResidualActionWrapper around CrowdNavEnv
    """

    def __init__(self, env: Any, cases: int = 10) -> None:
        import numpy as np

        observations = []
        for case in range(cases):
            obs, _ = env.reset(seed=case)
            for _ in range(1000):
                observations.append(obs)
                obs, _, terminated, truncated, _ = env.step(np.zeros(env.action_space.shape, dtype=np.float32))
                if terminated or truncated:
                    break
        self.obs = {key: np.stack([o[key] for o in observations]) for key in observations[0]}
        base = self.obs["base_action"].astype(np.float64)
        self.along = base / np.maximum(np.linalg.norm(base, axis=1, keepdims=True), 1e-6)
        if getattr(env, "residual_frame", "world") == "base":  # the residual's components are along and across
            self.along = np.tile([1.0, 0.0], (len(base), 1))
        self.across = np.stack((-self.along[:, 1], self.along[:, 0]), axis=1)
        self.scale = np.asarray(env.action_space.high, dtype=np.float64)

    def __call__(self, model: Any) -> dict[str, float]:
        import numpy as np
        import torch

        tensors = {key: torch.as_tensor(value, dtype=torch.float32) for key, value in self.obs.items()}
        with torch.no_grad():
            mean, log_std = model.actor.dist_params(tensors)
        online = np.tanh(mean.numpy().astype(np.float64))
        deployed = np.asarray(model.predict(self.obs, deterministic=True)[0], dtype=np.float64) / self.scale
        log_alpha = model.log_ent_coef
        alpha = float(log_alpha.detach().exp()) if log_alpha is not None else float(model.ent_coef_tensor)
        return {
            "log_std": float(log_std.mean()),
            "along": float((online * self.along).sum(1).mean()),
            "across": float((online * self.across).sum(1).mean()),
            "deployed_along": float((deployed * self.along).sum(1).mean()),
            "alpha": alpha,
        }


def main() -> None:
    import torch
    from stable_baselines3.common.callbacks import BaseCallback

    from sb3_irrl import IRRL
    from sb3_irrl.algorithms.irrl import BatchedIRRL
    from sb3_irrl.controllers import SocialForcePolicy
    from sb3_irrl.envs import CrowdNavEnv
    from sb3_irrl.evaluation import evaluate_navigation
    from sb3_irrl.experiments.hyperparams import parse_schedules
    from sb3_irrl.wrappers import ResidualActionWrapper

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--human-policy", default="orca", choices=["orca", "sfm"])
    parser.add_argument("--seeds", default="0-15")
    parser.add_argument("--steps", type=int, default=2000, help="environment steps per seed")
    parser.add_argument("--final-cases", type=int, default=100)
    parser.add_argument("--probe-steps", type=int, default=200, help="steps of the separate learner timed for the estimate")
    parser.add_argument("--hyperparams", default="{}", help="JSON IRRL constructor arguments added to every seed")
    parser.add_argument("--every", type=int, default=0, help="curve point every K training episodes (0: none)")
    parser.add_argument(
        "--wrapper-kwargs", default="{}", help='JSON ResidualActionWrapper arguments, e.g. {"residual_frame": "base"}'
    )
    parser.add_argument(
        "--env-kwargs", default="{}", help='JSON CrowdNavEnv arguments, e.g. {"scenario": "square_crossing"} (another task)'
    )
    parser.add_argument(
        "--residual-stats", action="store_true", help="log-std and residual along / across the base at each curve point"
    )
    parser.add_argument("--out", default=os.path.join("experiments", "results", "batched"))
    args = parser.parse_args()
    hyperparams: dict[str, Any] = json.loads(args.hyperparams)
    wrapper_kwargs: dict[str, Any] = json.loads(args.wrapper_kwargs)
    env_kwargs: dict[str, Any] = json.loads(args.env_kwargs)
    constructor_kwargs = parse_schedules(hyperparams)
    torch.set_num_threads(1)
    seeds = parse_seeds(args.seeds)
    os.makedirs(args.out, exist_ok=True)

    def make_env() -> Any:
        return ResidualActionWrapper(
            CrowdNavEnv(human_policy=args.human_policy, **env_kwargs), SocialForcePolicy(), **wrapper_kwargs
        )

    def make_model(seed: int) -> IRRL:
        return IRRL("GNNPolicy", make_env(), seed=seed, **constructor_kwargs)

    probe = make_model(seeds[0])
    started = time.perf_counter()
    probe.learn(args.probe_steps)
    separate_step_s = (time.perf_counter() - started) / args.probe_steps
    del probe

    batched = BatchedIRRL.from_seeds(make_model, seeds)
    eval_env = make_env()
    curves: list[list[dict[str, Any]]] = [[] for _ in seeds]

    residual_stats = ResidualStats(make_env()) if args.residual_stats else None

    def point(k: int, episode: int) -> None:
        model = batched.learners[k]
        result = evaluate_navigation(model, eval_env, 100)
        extra = residual_stats(model) if residual_stats is not None else {}
        curves[k].append(
            {
                "episode": episode,
                "steps": int(model.num_timesteps),
                "success": result.success_rate,
                "collision": result.collision_rate,
                "timeout": result.timeout_rate,
                "time": result.nav_time,
                "return": result.return_,
                **extra,
            }
        )
        stats = "".join(f" {key} {value:.3f}" for key, value in extra.items())
        print(f"[seed {seeds[k]}] episode {episode:5d} success {result.success_rate:.2f}{stats}", flush=True)

    class Curve(BaseCallback):
        def __init__(self, k: int) -> None:
            super().__init__()
            self.k, self.episodes = k, 0

        def _on_step(self) -> bool:
            if self.locals["dones"][0]:
                self.episodes += 1
                if self.episodes % args.every == 0:
                    batched.sync()  # the learner's own networks, before it is evaluated
                    point(self.k, self.episodes)
            return True

    callbacks: list[Any] | None = None
    if args.every > 0:
        for k in range(len(seeds)):
            point(k, 0)
        callbacks = [Curve(k) for k in range(len(seeds))]
    started = time.perf_counter()
    batched.learn(args.steps, callbacks=callbacks)
    train_s = time.perf_counter() - started
    rows = []
    for k, seed in enumerate(seeds):
        path = os.path.join(args.out, f"{args.human_policy}_seed{seed}.zip")
        batched.save(k, path)
        model = IRRL.load(path, env=make_env())  # what a separate run would have saved
        result = evaluate_navigation(model, eval_env, args.final_cases)
        row = {
            "seed": seed,
            "steps": int(model.num_timesteps),
            "episodes": int(batched.learners[k]._episode_num),
            "success": result.success_rate,
            "collision": result.collision_rate,
            "timeout": result.timeout_rate,
            "time": result.nav_time,
            "return": result.return_,
        }
        rows.append(row)
        final = {key: row[key] for key in ("success", "collision", "timeout", "time", "return")}
        record = {
            "human_policy": args.human_policy,
            "seed": seed,
            "steps": row["steps"],
            "episodes": row["episodes"],
            "minutes": train_s / 60.0,
            "hyperparams": hyperparams,
            "wrapper_kwargs": wrapper_kwargs,
            "env_kwargs": env_kwargs,
            "curve": curves[k],
            "final": final,
        }
        with open(os.path.join(args.out, f"{args.human_policy}_seed{seed}.json"), "w") as f:
            json.dump(record, f, indent=1)
        print(f"seed {seed:3d}: success {row['success']:.3f} collision {row['collision']:.3f} return {row['return']:.3f}")

    def mean_std(key: str) -> str:
        values = [row[key] for row in rows]
        return f"{statistics.mean(values):.3f} ± {statistics.pstdev(values):.3f}"

    lines = [
        f"IRRL defaults{' + ' + args.hyperparams if hyperparams else ''}, {args.human_policy} pedestrians, "
        f"{len(seeds)} seeds in one BatchedIRRL, {args.steps} steps each, "
        f"final model on {args.final_cases} test cases",
        "",
        "| seed | episodes | success | collision | timeout | return |",
        "|---|---|---|---|---|---|",
        *(
            f"| {r['seed']} | {r['episodes']} | {r['success']:.3f} | {r['collision']:.3f} | {r['timeout']:.3f} | "
            f"{r['return']:.3f} |"
            for r in rows
        ),
        f"| mean ± std | | {mean_std('success')} | {mean_std('collision')} | {mean_std('timeout')} | {mean_std('return')} |",
        "",
        f"training wall time: {train_s:.0f} s batched; separate runs estimated at "
        f"{separate_step_s * args.steps * len(seeds):.0f} s "
        f"({separate_step_s * 1e3:.1f} ms per step of one learner, measured in the same process)",
    ]
    table = "\n".join(lines)
    print(table)
    with open(os.path.join(args.out, "table.md"), "w") as f:
        f.write(table + "\n")
    summary = {
        "seeds": seeds,
        "steps": args.steps,
        "rows": rows,
        "train_s": train_s,
        "separate_step_ms": separate_step_s * 1e3,
        "separate_estimate_s": separate_step_s * args.steps * len(seeds),
    }
    with open(os.path.join(args.out, "summary.json"), "w") as f:
        json.dump(summary, f, indent=2)


if __name__ == "__main__":
    main()
