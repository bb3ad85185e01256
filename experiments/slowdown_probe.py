"""How much would simply slowing the SFM base down gain? A family of fixed residual policies on the test cases.

    python experiments/slowdown_probe.py --human-policy orca --cases 500
    python experiments/slowdown_probe.py --human-policy sfm --k 0.02 --sideways 0.02 -0.02
    python experiments/slowdown_probe.py --human-policy orca --n-humans 10 --k 0 0.1 0.2 0.3

The residual ``-k * base / |base|`` (m/s, each component then clipped to the residual scale) slows the SFM base
by about ``k`` without turning it. Prints success, collision, time and the paper's return (per-step gamma 0.99)
for each ``k``: the shape of the return along this one direction of policy space, starting at the base (k = 0),
is what a learner that starts at the base with a small exploration noise sees first. ``--sideways s`` adds
policies that push ``s`` m/s to the left of the base's direction (right for ``s < 0``) at the base's speed:
whether the base's outcomes survive small changes at all. Writes nothing.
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


def sideways(s: float) -> Callable[[dict[str, np.ndarray]], np.ndarray]:
    """A controller ``obs -> residual`` that pushes ``s`` m/s perpendicular to the base (left for ``s > 0``)."""

    def policy(obs: dict[str, np.ndarray]) -> np.ndarray:
        base = np.asarray(obs["base_action"], dtype=np.float64)
        norm = float(np.linalg.norm(base))
        return (s * np.array([-base[1], base[0]]) / norm if norm > 1e-6 else np.zeros(2)).astype(np.float32)

    return policy


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--human-policy", choices=["sfm", "orca"], default="orca")
    parser.add_argument("--residual-scale", type=float, default=0.3)
    parser.add_argument("--cases", type=int, default=500)
    parser.add_argument("--k", type=float, nargs="+", default=[0.0, 0.05, 0.1, 0.15, 0.2, 0.3])
    parser.add_argument("--sideways", type=float, nargs="*", default=[], help="sideways pushes [m/s] to try too")
    parser.add_argument("--n-humans", type=int, default=None, help="pedestrians (default: the task's 5)")
    args = parser.parse_args()
    env_kwargs = {} if args.n_humans is None else {"n_humans": args.n_humans}
    print(f"{args.human_policy} pedestrians, {args.cases} test cases{f', {args.n_humans} pedestrians' if env_kwargs else ''}")
    print("| residual [m/s] | success | collision | time [s] | return |")
    print("|---|:-:|:-:|:-:|:-:|")
    policies = [(f"slower by {k:.2f}", slow_down(k)) for k in args.k]
    policies += [(f"sideways {s:+.2f}", sideways(s)) for s in args.sideways]
    for name, policy in policies:
        env = make_env(args.human_policy, wrapper_kwargs={"residual_scale": args.residual_scale}, **env_kwargs)
        m = evaluate_navigation(policy, env, n_episodes=args.cases).as_dict()
        print(
            f"| {name} | {m['success_rate']:.3f} | {m['collision_rate']:.3f} | {m['nav_time']:.2f} | {m['return']:.3f} |",
            flush=True,
        )


if __name__ == "__main__":
    main()
