"""Per-episode trace of one IRRL run: the executed and deterministic residual, log-std, temperature, outcome.

Usage: ``python probe.py SEED '<hyperparameters as JSON>' STEPS OUT.json [sfm|orca] [TEST_CASES]``. The mean
advantage of the likelihood-ratio term per episode is logged only with ``prototype.patch`` applied (it adds the
``_ADV_STATE`` counters to ``sb3_irrl.algorithms.irrl.functional``); the package itself has no such hook.
"""

import json
import sys
from typing import Any

import numpy as np
import torch as th
from stable_baselines3.common.callbacks import BaseCallback

from sb3_irrl import IRRL
from sb3_irrl.algorithms.irrl import functional
from sb3_irrl.controllers import SocialForcePolicy
from sb3_irrl.envs import CrowdNavEnv
from sb3_irrl.evaluation import evaluate_navigation
from sb3_irrl.experiments.hyperparams import parse_schedules
from sb3_irrl.wrappers import ResidualActionWrapper


class EpisodeTrace(BaseCallback):
    """One row per training episode."""

    def __init__(self) -> None:
        super().__init__()
        self.rows: list[dict[str, Any]] = []
        self.actions: list[list[float]] = []

    def _on_step(self) -> bool:
        self.actions.append(np.asarray(self.locals["buffer_actions"]).reshape(-1).tolist())
        if not self.locals["dones"][0]:
            return True
        model = self.model
        info = self.locals["infos"][0]
        with th.no_grad():
            mean, log_std = model.actor.dist_params(model._obs_to_tensor(self.locals["new_obs"]))
        row = {
            "episode": len(self.rows),
            "steps": self.num_timesteps,
            "mean_action": np.array(self.actions).mean(0).tolist(),
            "deterministic": th.tanh(mean).reshape(-1).tolist(),
            "log_std": log_std.reshape(-1).tolist(),
            "alpha": float(model.log_ent_coef.exp()) if model.log_ent_coef is not None else float("nan"),
            "success": bool(info.get("is_success", False)),
        }
        counters = getattr(functional, "_ADV_STATE", None)
        if counters is not None:
            row["advantage"] = counters.get("sum", 0.0) / max(counters.get("n", 0), 1)
            counters["sum"], counters["n"] = 0.0, 0
        self.rows.append(row)
        self.actions = []
        return True


def main() -> None:
    seed, hyperparams, steps, out = int(sys.argv[1]), json.loads(sys.argv[2]), int(sys.argv[3]), sys.argv[4]
    human_policy = sys.argv[5] if len(sys.argv) > 5 else "orca"
    cases = int(sys.argv[6]) if len(sys.argv) > 6 else 500
    th.set_num_threads(1)
    env = ResidualActionWrapper(CrowdNavEnv(human_policy=human_policy), SocialForcePolicy())
    model = IRRL("GNNPolicy", env, seed=seed, **parse_schedules(hyperparams))
    trace = EpisodeTrace()
    model.learn(steps, callback=trace)
    with open(out, "w") as handle:
        json.dump(trace.rows, handle)
    result = evaluate_navigation(
        model, ResidualActionWrapper(CrowdNavEnv(human_policy=human_policy), SocialForcePolicy()), cases
    )
    print(
        json.dumps(
            {"seed": seed, "episodes": len(trace.rows), "success": result.success_rate, "collision": result.collision_rate}
        )
    )


if __name__ == "__main__":
    main()
