"""Where does a trained residual change the base's outcome? Each test case run by the base and by the model.

    python experiments/outcome_flips.py experiments/results/irrl_gamma995/sfm_seed0.zip --human-policy sfm --cases 100

For every case whose outcome differs (success -> collision or back), prints the step count and the residual over
the last 8 steps split into its component along the base's direction (positive: faster than the base) and across
it, with the base's speed there (below ``v_pref`` where the base brakes for pedestrians). Ends with percentiles of
the residual's size over all steps. Writes nothing.
"""

from __future__ import annotations

import argparse
from typing import TYPE_CHECKING, Any

import gymnasium as gym
import numpy as np

if TYPE_CHECKING:
    from sb3_irrl import IRRL

from sb3_irrl.experiments.hyperparams import make_env

LAST_STEPS = 8


def run_case(env: gym.Env, case: int, model: IRRL | None) -> tuple[str, np.ndarray]:
    """:return: the outcome (S, C or T) and per step (along, across, base speed)."""
    obs, _ = env.reset(options={"phase": "test", "case": case})
    rows: list[tuple[float, float, float]] = []
    done = False
    info: dict[str, Any] = {}
    while not done:
        action = np.zeros(2, np.float32) if model is None else model.predict(obs, deterministic=True)[0]
        base = np.asarray(obs["base_action"], dtype=np.float64).reshape(-1)[:2]
        speed = float(np.linalg.norm(base))
        unit = base / speed if speed > 1e-6 else np.array([1.0, 0.0])
        residual = np.asarray(action, dtype=np.float64).reshape(-1)[:2]
        rows.append((residual @ unit, residual[1] * unit[0] - residual[0] * unit[1], speed))
        obs, _, terminated, truncated, info = env.step(action)
        done = terminated or truncated
    outcome = "S" if info.get("is_success") else "C" if info.get("collision") else "T"
    return outcome, np.array(rows)


def main() -> None:
    from sb3_irrl import IRRL

    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("model")
    parser.add_argument("--human-policy", choices=["sfm", "orca"], default="sfm")
    parser.add_argument("--cases", type=int, default=100)
    args = parser.parse_args()
    env = make_env(args.human_policy)
    model = IRRL.load(args.model, device="cpu")
    steps = []
    print("| case | base -> model | steps | along [m/s] | across [m/s] | base speed [m/s] |")
    print("|---:|:-:|---:|:-:|:-:|:-:|")
    for case in range(args.cases):
        base_outcome, _ = run_case(env, case, None)
        outcome, rows = run_case(env, case, model)
        steps.append(rows)
        if outcome != base_outcome:
            last = rows[-LAST_STEPS:]
            print(
                f"| {case} | {base_outcome} -> {outcome} | {len(rows)} | {last[:, 0].mean():+.3f} | "
                f"{last[:, 1].mean():+.3f} | {last[:, 2].mean():.2f} |",
                flush=True,
            )
    size = np.linalg.norm(np.concatenate(steps)[:, :2], axis=1)
    print(
        "residual size [m/s], percentiles 50 / 90 / 99 / max:",
        " / ".join(f"{v:.3f}" for v in np.percentile(size, [50, 90, 99, 100])),
    )


if __name__ == "__main__":
    main()
