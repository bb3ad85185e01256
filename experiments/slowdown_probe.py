"""How much would simply slowing the SFM base down gain? A family of fixed residual policies on the test cases.

    python experiments/slowdown_probe.py --human-policy orca --cases 500

The residual ``-k * base / |base|`` (m/s, each component then clipped to the residual scale) slows the SFM base
by about ``k`` without turning it. Prints success, collision, time and the paper's return (per-step gamma 0.99)
for each ``k``: the shape of the return along this one direction of policy space, starting at the base (k = 0),
is what a learner that starts at the base with a small exploration noise sees first. Writes nothing.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable

import numpy as np

from sb3_irrl.evaluation import evaluate_navigation
from sb3_irrl.experiments.hyperparams import make_env


def slow_down(k: float) -> Callable[[dict[str, np.ndarray]], np.ndarray]:
    """A controller ``obs -> residual`` that slows the base by about ``k`` m/s."""

    def policy(obs: dict[str, np.ndarray]) -> np.ndarray:
        base = np.asarray(obs["base_action"], dtype=np.float64)
        norm = float(np.linalg.norm(base))
        return (-k * base / norm if norm > 1e-6 else np.zeros(2)).astype(np.float32)

    return policy


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--human-policy", choices=["sfm", "orca"], default="orca")
    parser.add_argument("--residual-scale", type=float, default=0.3)
    parser.add_argument("--cases", type=int, default=500)
    parser.add_argument("--k", type=float, nargs="+", default=[0.0, 0.05, 0.1, 0.15, 0.2, 0.3])
    args = parser.parse_args()
    print(f"{args.human_policy} pedestrians, {args.cases} test cases")
    print("| slow-down k [m/s] | success | collision | time [s] | return |")
    print("|---:|:-:|:-:|:-:|:-:|")
    for k in args.k:
        env = make_env(args.human_policy, wrapper_kwargs={"residual_scale": args.residual_scale})
        m = evaluate_navigation(slow_down(k), env, n_episodes=args.cases).as_dict()
        print(
            f"| {k:.2f} | {m['success_rate']:.3f} | {m['collision_rate']:.3f} | {m['nav_time']:.2f} | {m['return']:.3f} |",
            flush=True,
        )


if __name__ == "__main__":
    main()
