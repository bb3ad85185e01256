"""Grid search of the SocialForcePolicy constants against the paper's SFM base row (Table I).

Every configuration runs on the 500 CrowdNav test cases with cooperative (robot-visible) SFM and ORCA
pedestrians. The score is the summed absolute gap to the paper's success rate plus the navigation-time gap
(in units of 10 s) and the return gap, plus the timeout rate (the paper's SFM fails by collisions):

    score = sum over crowds |success - target| + |nav_time - target_time| / 10 + |return - target| + timeout_rate

Usage (one process; about 10 s per configuration and crowd on one core)::

    python benchmarks/calibrate_social_force.py --strength 2 5 10 --range 0.1 0.2 0.3 --anisotropy 1 0.5

Writes a table to stdout and every row to ``benchmarks/results/calibrate_social_force.json``.
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import os
import time

import numpy as np

from sb3_irrl.controllers import SocialForcePolicy
from sb3_irrl.envs import CrowdNavEnv
from sb3_irrl.evaluation import evaluate_navigation

#: The paper's SFM (base policy) row of Table I: success, collision, time [s], return.
PAPER_SFM_ROW = {"sfm": (0.806, 0.194, 10.00, 0.466), "orca": (0.786, 0.214, 8.71, 0.473)}


def score(results: dict[str, dict[str, float]]) -> float:
    """Distance of a configuration's rows to the paper's SFM row (lower is better)."""
    total = 0.0
    for crowd, metrics in results.items():
        success, _, nav_time, ret = PAPER_SFM_ROW[crowd]
        total += abs(metrics["success_rate"] - success) + metrics["timeout_rate"] + abs(metrics["return"] - ret)
        total += abs(metrics["nav_time"] - nav_time) / 10.0 if math.isfinite(metrics["nav_time"]) else 1.0
    return total


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--strength", type=float, nargs="+", default=[2.0, 5.0, 10.0], help="A [m/s^2]")
    parser.add_argument("--range", type=float, nargs="+", default=[0.1, 0.2, 0.3], help="B [m]")
    parser.add_argument("--anisotropy", type=float, nargs="+", default=[1.0], help="lambda")
    parser.add_argument("--tau", type=float, nargs="+", default=[0.5], help="relaxation time [s]")
    parser.add_argument("--fov", type=float, nargs="+", default=[360.0], help="field of view [deg]")
    parser.add_argument("--lookahead", type=float, nargs="+", default=[0.0], help="prediction horizon [s]")
    parser.add_argument("--fov-weight", type=float, default=0.5, help="weight outside the field of view")
    parser.add_argument("--episodes", type=int, default=500)
    parser.add_argument("--human-policy", nargs="+", default=["sfm", "orca"], choices=["sfm", "orca"])
    parser.add_argument("--output", default=os.path.join(os.path.dirname(__file__), "results", "calibrate_social_force.json"))
    args = parser.parse_args()

    rows = []
    if os.path.exists(args.output):
        with open(args.output) as file:
            rows = json.load(file)
    envs = {crowd: CrowdNavEnv(human_policy=crowd, robot_visible=True) for crowd in args.human_policy}
    grid = itertools.product(args.strength, args.range, args.anisotropy, args.tau, args.fov, args.lookahead)
    for strength, rng, anisotropy, tau, fov, lookahead in grid:
        params = {
            "repulsion_strength": strength,
            "repulsion_range": rng,
            "anisotropy": anisotropy,
            "tau": tau,
            "fov": float(np.deg2rad(fov)),
            "fov_weight": args.fov_weight if fov < 360 else 1.0,
            "lookahead": lookahead,
        }
        policy = SocialForcePolicy(**params)
        results = {}
        start = time.perf_counter()
        for crowd, env in envs.items():
            metrics = evaluate_navigation(policy, env, n_episodes=args.episodes)
            results[crowd] = {k: v for k, v in metrics.as_dict().items() if k != "n_episodes"}
        elapsed = time.perf_counter() - start
        row = {"params": params, "fov_deg": fov, "episodes": args.episodes, "results": results}
        if set(results) == {"sfm", "orca"}:
            row["score"] = score(results)
        rows.append(row)
        cells = " | ".join(
            f"{crowd}: {r['success_rate']:.3f}/{r['collision_rate']:.3f}/{r['timeout_rate']:.3f} {r['nav_time']:.2f}s "
            f"R {r['return']:.3f}"
            for crowd, r in results.items()
        )
        print(
            f"A={strength:<5g} B={rng:<5g} lam={anisotropy:<4g} tau={tau:<4g} fov={fov:<4g} T={lookahead:<4g} | {cells} | "
            f"score {row.get('score', float('nan')):.3f} ({elapsed:.0f}s)",
            flush=True,
        )
        os.makedirs(os.path.dirname(args.output), exist_ok=True)
        with open(args.output, "w") as file:
            json.dump(rows, file, indent=1)


if __name__ == "__main__":
    main()
