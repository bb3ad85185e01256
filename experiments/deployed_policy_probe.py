"""What the deployed (averaged) actor owes to the average: trained models evaluated as deployed and changed at test time.

For every model, on the first ``--cases`` CrowdNav test cases (deterministic policies): the deployed policy (the
averaged actor), its residual scaled by each ``--scales`` factor (``clip(k * residual, -1, 1)`` in the wrapper's
``[-1, 1]`` units), and the online (learning) actor in its place. Prints one row per model and writes the figures as
JSON.

    python experiments/deployed_policy_probe.py runs/orca_seed0.zip runs/orca_seed1.zip --human-policy orca \
        --out experiments/results/irrl_orca_plateau/deployed_policy_probe.json
"""

from __future__ import annotations

import argparse
import json
import os
from typing import Any

import numpy as np

from sb3_irrl.experiments.hyperparams import make_env


class ScaledResidual:
    """A model whose residual action is multiplied by ``scale`` (and clipped to the action bounds)."""

    def __init__(self, model: Any, scale: float) -> None:
        self.model, self.scale = model, scale

    def predict(self, obs: Any, state: Any = None, episode_start: Any = None, deterministic: bool = True) -> Any:
        action, state = self.model.predict(obs, state=state, episode_start=episode_start, deterministic=deterministic)
        return np.clip(action * self.scale, -1.0, 1.0), state


def main() -> None:
    import torch

    from sb3_irrl import IRRL
    from sb3_irrl.evaluation import evaluate_navigation

    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("models", nargs="+", help="IRRL .zip files (with an averaged actor)")
    parser.add_argument("--human-policy", choices=["sfm", "orca"], default="orca")
    parser.add_argument("--cases", type=int, default=500)
    parser.add_argument("--scales", type=float, nargs="*", default=[0.6, 1.4])
    parser.add_argument("--out", default=None, help="JSON file of the figures")
    args = parser.parse_args()
    torch.set_num_threads(1)
    env = make_env(args.human_policy)
    rows: dict[str, dict[str, float]] = {}
    for path in args.models:
        model = IRRL.load(path, env=env, device="cpu")
        if model.policy.actor_average is None:
            raise SystemExit(f"{path}: the model keeps no averaged actor (actor_averaging=0)")
        row = {"deployed": evaluate_navigation(model, env, args.cases).success_rate}
        for scale in args.scales:
            row[f"residual x{scale:g}"] = evaluate_navigation(ScaledResidual(model, scale), env, args.cases).success_rate
        average, model.policy.actor_average = model.policy.actor_average, None  # predict() falls back to the actor
        try:
            row["online actor"] = evaluate_navigation(model, env, args.cases).success_rate
        finally:
            model.policy.actor_average = average
        rows[os.path.basename(path)] = row
        print(os.path.basename(path), "  ".join(f"{name} {value:.3f}" for name, value in row.items()), flush=True)
    names = list(next(iter(rows.values())))
    print("mean", "  ".join(f"{name} {np.mean([row[name] for row in rows.values()]):.3f}" for name in names))
    if args.out:
        with open(args.out, "w") as f:
            json.dump({"human_policy": args.human_policy, "cases": args.cases, "success": rows}, f, indent=1)


if __name__ == "__main__":
    main()
