"""Is the critic's action gradient right where a trained residual turns a success into a collision?

    python experiments/action_gradient_probe.py MODEL --human-policy sfm --cases 100 --shift 0.1

For every test case that the base controller solves and the model does not (success -> collision), each of the
last 8 states before the collision is copied and the model's action there is shifted by ``shift`` m/s along the
base's direction (faster) and against it (slower). For both shifts the critic's value ``Q(s, a)`` is compared
with the true discounted return of that action followed by the model's own deterministic policy (a rollout from
the copied state: the simulator is deterministic given its state). The table gives, per state, the critic's
``Q(faster) - Q(slower)`` beside the rollouts' ``G(faster) - G(slower)`` and their outcomes; the summary counts
how often the critic prefers the faster action, how often the rollouts do, and how often the two agree.
Writes nothing.
"""

from __future__ import annotations

import argparse
import copy
from typing import TYPE_CHECKING, Any

import gymnasium as gym
import numpy as np
import torch as th

if TYPE_CHECKING:
    from sb3_irrl import IRRL

from sb3_irrl.experiments.hyperparams import make_env

LAST_STEPS = 8


def _outcome(info: dict[str, Any]) -> str:
    return "S" if info.get("is_success") else "C" if info.get("collision") else "T"


def rollout(env: gym.Env, obs: Any, first_action: np.ndarray, model: IRRL | None, gamma: float) -> tuple[float, str]:
    """:return: the discounted return of ``first_action`` then the model's (or the base's) actions, and the outcome."""
    action, ret, discount = first_action, 0.0, 1.0
    while True:
        obs, reward, terminated, truncated, info = env.step(action)
        ret += discount * float(reward)
        discount *= gamma
        if terminated or truncated:
            return ret, _outcome(info)
        action = np.zeros(2, np.float32) if model is None else model.predict(obs, deterministic=True)[0]


def critic_value(model: IRRL, obs: Any, action: np.ndarray) -> float:
    obs_tensor, _ = model.policy.obs_to_tensor(obs)
    scaled = th.as_tensor(model.policy.scale_action(action), dtype=th.float32).reshape(1, -1)
    with th.no_grad():
        return float(model.critic(obs_tensor, scaled).item())  # type: ignore[arg-type]


def main() -> None:
    from sb3_irrl import IRRL

    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("model")
    parser.add_argument("--human-policy", choices=["sfm", "orca"], default="sfm")
    parser.add_argument("--cases", type=int, default=100)
    parser.add_argument("--shift", type=float, default=0.1, help="m/s along the base's direction")
    args = parser.parse_args()
    env = make_env(args.human_policy)
    model = IRRL.load(args.model, device="cpu")
    low, high = env.action_space.low, env.action_space.high  # type: ignore[attr-defined]
    print("| case | step | base speed | Q(faster) - Q(slower) | G(faster) - G(slower) | outcomes faster / slower |")
    print("|---:|---:|:-:|:-:|:-:|:-:|")
    critic_faster = rollout_faster = agree = states = 0
    for case in range(args.cases):
        obs, _ = env.reset(options={"phase": "test", "case": case})
        _, base_outcome = rollout(copy.deepcopy(env), obs, np.zeros(2, np.float32), None, model.gamma)
        if base_outcome != "S":
            continue
        snapshots: list[tuple[gym.Env, Any]] = []
        done, info = False, {}
        while not done:
            snapshots.append((copy.deepcopy(env), obs))
            action = model.predict(obs, deterministic=True)[0]
            obs, _, terminated, truncated, info = env.step(action)
            done = terminated or truncated
        if _outcome(info) != "C":
            continue
        for step in range(max(0, len(snapshots) - LAST_STEPS), len(snapshots)):
            saved_env, saved_obs = snapshots[step]
            base = np.asarray(saved_obs["base_action"], dtype=np.float64).reshape(-1)[:2]
            speed = float(np.linalg.norm(base))
            unit = base / speed if speed > 1e-6 else np.array([1.0, 0.0])
            action = model.predict(saved_obs, deterministic=True)[0].astype(np.float64)
            values, returns, outcomes = [], [], []
            for sign in (1.0, -1.0):
                shifted = np.clip(action + sign * args.shift * unit, low, high).astype(np.float32)
                values.append(critic_value(model, saved_obs, shifted))
                ret, outcome = rollout(copy.deepcopy(saved_env), saved_obs, shifted, model, model.gamma)
                returns.append(ret)
                outcomes.append(outcome)
            dq, dg = values[0] - values[1], returns[0] - returns[1]
            states += 1
            critic_faster += dq > 0
            rollout_faster += dg > 0
            agree += (dq > 0) == (dg > 0)
            print(f"| {case} | {step} | {speed:.2f} | {dq:+.4f} | {dg:+.4f} | {outcomes[0]} / {outcomes[1]} |", flush=True)
    print(
        f"states {states}: the critic prefers faster in {critic_faster}, the rollouts in {rollout_faster}; "
        f"they agree in {agree}"
    )


if __name__ == "__main__":
    main()
