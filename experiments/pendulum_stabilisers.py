"""IRRL with ``MlpPolicy`` on Pendulum-v1: AVG's defaults against the crowd task's stabilisers.

    python experiments/pendulum_stabilisers.py --setting avg --seed 0
    python experiments/pendulum_stabilisers.py --setting stabilisers --seed 0
    python experiments/pendulum_stabilisers.py --setting episode_exploration --seed 0

All normalize rewards with ``VecNormalize``; ``avg`` also its observations, ``stabilisers`` uses the policy's own
input normalization instead, with the tanh log-std bound in [-5, 2], the averaged actor (tau 1e-4) and the
actor rate 0.0063 decaying linearly to 0. ``episode_exploration_action_gradient`` is AVG's setting with the
exploration and actor term of ``GNNPolicy``'s defaults: noise correlated over about an episode (0.995, Pendulum's
episodes are 200 steps), ``gamma=0.995``, the likelihood-ratio term at ``c = 5, lambda = 0.99`` on centered
advantages (1e-3), next to the critic's action gradient (``action_gradient_coef=1``); ``episode_exploration`` the
same without the critic's action gradient (``action_gradient_coef=0``). ``--hyperparams`` (JSON) adds arguments
over a setting's, to add one part at a time (``--setting avg --hyperparams '{"noise_correlation": 0.995}'``).
Prints the mean return of the last 10 training episodes (30,000 steps).
"""

import argparse
import json

import numpy as np
import torch as th
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.utils import LinearSchedule
from stable_baselines3.common.vec_env import VecNormalize

from sb3_irrl import IRRL


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    settings = ["avg", "stabilisers", "episode_exploration", "episode_exploration_action_gradient"]
    parser.add_argument("--setting", choices=settings, default="avg")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--steps", type=int, default=30_000)
    parser.add_argument("--hyperparams", default="{}", help="JSON IRRL arguments over the setting's, to isolate one part")
    args = parser.parse_args()
    th.set_num_threads(1)
    stabilisers = args.setting == "stabilisers"
    venv = make_vec_env("Pendulum-v1", n_envs=1, seed=args.seed)
    env = VecNormalize(venv, norm_obs=not stabilisers, norm_reward=True)
    kwargs: dict = {}
    if stabilisers:
        kwargs = {
            "actor_averaging": 1e-4,
            "actor_learning_rate": LinearSchedule(0.0063, 0.0, 1.0),
            "policy_kwargs": {
                "log_std_bound": "tanh",
                "log_std_min": -5.0,
                "log_std_max": 2.0,
                "log_std_init": 0.0,
                "normalize_inputs": True,
            },
        }
    if args.setting.startswith("episode_exploration"):
        kwargs = {
            "noise_correlation": 0.995,
            "gamma": 0.995,
            "likelihood_ratio_coef": 5.0,
            "likelihood_ratio_lambda": 0.99,
            "advantage_centering": 1e-3,
            "action_gradient_coef": 1.0 if args.setting.endswith("action_gradient") else 0.0,
        }
    extra = json.loads(args.hyperparams)
    kwargs.update(extra)
    model = IRRL("MlpPolicy", env, seed=args.seed, **kwargs)
    model.learn(args.steps)
    returns = env.venv.envs[0].get_episode_rewards()  # type: ignore[attr-defined]
    result = {"setting": args.setting, "hyperparams": extra, "seed": args.seed}
    print(json.dumps({**result, "last10_return": float(np.mean(returns[-10:]))}))


if __name__ == "__main__":
    main()
