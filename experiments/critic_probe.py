"""Does a trained IRRL critic see the pedestrians? Its Q-values against the real returns, and its attention.

    python experiments/critic_probe.py results/irrl/orca_seed0_model.zip --human-policy orca --cases 200

Runs the deterministic policy on CrowdNav test cases, records ``Q(s_t, a_t)`` at every step and the discounted
return-to-go ``G_t`` (the critic's own ``gamma``), and prints, separately for episodes ending in a collision and
in success, the mean ``Q`` and ``G`` k steps before the end. A critic that sees a collision coming has ``Q``
near ``G = -0.25`` one step before it; a critic that is blind to the crowd predicts there what it predicts
everywhere. Also prints the weight the actor's and the critic's GATv2 put on the pedestrians (``1 - alpha`` of
the robot's self-loop) and how much ``Q`` moves when the nearest pedestrian is moved away. Writes nothing.
"""

from __future__ import annotations

import argparse

import numpy as np
import torch as th

from sb3_irrl import IRRL
from sb3_irrl.experiments.hyperparams import make_env


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("model")
    parser.add_argument("--human-policy", choices=["sfm", "orca"], default="sfm")
    parser.add_argument("--residual-scale", type=float, default=0.3)
    parser.add_argument("--cases", type=int, default=200)
    args = parser.parse_args()
    th.set_num_threads(1)
    env = make_env(args.human_policy, wrapper_kwargs={"residual_scale": args.residual_scale})
    model = IRRL.load(args.model, env=env)
    episodes: dict[str, list[tuple[np.ndarray, np.ndarray]]] = {"collision": [], "success": [], "timeout": []}
    all_obs: list[dict[str, np.ndarray]] = []
    all_actions: list[np.ndarray] = []
    q_all, g_all = [], []
    for case in range(args.cases):
        obs, _ = env.reset(options={"case": case})
        qs, rewards = [], []
        while True:
            action, _ = model.predict(obs, deterministic=True)
            obs_tensor, _ = model.policy.obs_to_tensor(obs)
            with th.no_grad():
                qs.append(float(model.critic(obs_tensor, th.as_tensor(action[None], dtype=th.float32))[0, 0]))
            all_obs.append(obs)
            all_actions.append(action)
            obs, reward, terminated, truncated, info = env.step(action)
            rewards.append(float(reward))
            if terminated or truncated:
                break
        returns = np.zeros(len(rewards))
        acc = 0.0 if terminated else qs[-1]  # a truncated episode bootstraps (rare: time-outs)
        for t in reversed(range(len(rewards))):
            acc = rewards[t] + model.gamma * acc
            returns[t] = acc
        kind = "success" if info.get("is_success") else ("collision" if info.get("collision") else "timeout")
        episodes[kind].append((np.array(qs), returns))
        q_all += qs
        g_all += list(returns)
    print(f"{args.model}: {args.cases} test cases, corr(Q, G) = {np.corrcoef(q_all, g_all)[0, 1]:.3f}")
    for kind, rows in episodes.items():
        if not rows:
            continue
        parts = []
        for k in (1, 2, 4, 8, 16):
            picked = [(q[-k], g[-k]) for q, g in rows if len(q) >= k]
            parts.append(f"k={k}: Q {np.mean([p[0] for p in picked]):+.3f} G {np.mean([p[1] for p in picked]):+.3f}")
        print(f"  {kind:9s} n={len(rows):3d}  " + " | ".join(parts))
    batch = {key: th.as_tensor(np.stack([o[key] for o in all_obs])) for key in all_obs[0]}
    for name in ("actor", "critic"):
        extractor = getattr(model, name).features_extractor
        if hasattr(extractor, "robot_attention"):
            alpha = extractor.robot_attention(batch)[:, :, 0]
            crowd = alpha[:, 1:]
            print(
                f"  {name} attention: on the crowd {float(1 - alpha[:, 0].mean()):.3f}, largest single pedestrian "
                f"weight {float(crowd.max(1).values.mean()):.3f}"
            )
    # Q's response to moving the nearest pedestrian 5 m further away along its bearing
    humans = batch["humans"].clone()
    nearest = humans[:, :, :2].norm(dim=2).argmin(1)
    rows = th.arange(humans.shape[0])
    position = humans[rows, nearest, :2]
    humans[rows, nearest, :2] = position + 5.0 * position / position.norm(dim=1, keepdim=True).clamp_min(1e-6)
    actions = th.as_tensor(np.stack(all_actions), dtype=th.float32)
    with th.no_grad():
        q_near = model.critic(batch, actions)[:, 0]
        q_far = model.critic(dict(batch, humans=humans), actions)[:, 0]
    close = position.norm(dim=1) < 1.5
    print(
        f"  Q(nearest pedestrian moved 5 m away) - Q: mean {float((q_far - q_near).mean()):+.4f}, "
        f"when it is within 1.5 m {float((q_far - q_near)[close].mean()) if bool(close.any()) else float('nan'):+.4f}"
    )


if __name__ == "__main__":
    main()
