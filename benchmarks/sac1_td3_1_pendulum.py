"""SAC1 / TD3_1 on Pendulum-v1: the deterministic policy's mean return over 10 evaluation episodes every few steps.

One setting (a JSON object of constructor arguments, plus two of this script: ``"vecnormalize"``, the arguments of
SB3's ``VecNormalize`` for observations and rewards, and ``"reward_scale"``, a constant reward factor) over several
seeds, one thread, one process. The evaluation episodes of seed ``k`` start from ``Pendulum-v1`` seeded ``1000 + k``;
with ``vecnormalize`` they see the training statistics, frozen.

Usage::

    python benchmarks/sac1_td3_1_pendulum.py td3_1 --seeds 0 1 2 --steps 20000 --every 5000 \\
        --setting '{"vecnormalize": {"gamma": 0.99}, "policy_kwargs": {"net_arch": [64, 64]}}'

Prints one line per seed (the returns at each evaluation and the CPU milliseconds per training step).
"""

import argparse
import json
import time
from typing import Any

import gymnasium as gym
import numpy as np
import torch as th
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.vec_env import VecEnv, VecNormalize

from sb3_irrl.algorithms.sac1 import SAC1
from sb3_irrl.algorithms.td3_1 import TD3_1

ALGOS = {"sac1": SAC1, "td3_1": TD3_1}


def make_env(seed: int, reward_scale: float) -> VecEnv:
    def scale(env: gym.Env) -> gym.Env:
        return gym.wrappers.TransformReward(env, lambda reward: reward_scale * reward)

    return make_vec_env("Pendulum-v1", n_envs=1, seed=seed, wrapper_class=scale if reward_scale != 1.0 else None)


def evaluate(model: Any, seed: int, train_env: VecEnv) -> float:
    eval_env: VecEnv = make_vec_env("Pendulum-v1", n_envs=1, seed=1000 + seed)
    if isinstance(train_env, VecNormalize):
        eval_env = VecNormalize(eval_env, training=False, norm_reward=False)
        eval_env.obs_rms = train_env.obs_rms
    mean, _ = evaluate_policy(model, eval_env, n_eval_episodes=10, deterministic=True, warn=False)
    return float(mean)


def run_seed(algo: str, seed: int, steps: int, every: int, setting: dict[str, Any]) -> tuple[list[int], float]:
    th.set_num_threads(1)
    setting = json.loads(json.dumps(setting))  # a fresh copy: SB3 extends policy_kwargs
    normalize = setting.pop("vecnormalize", None)
    env = make_env(seed, float(setting.pop("reward_scale", 1.0)))
    if normalize is not None:
        env = VecNormalize(env, **normalize)
    if "optimizer_kwargs" in setting.get("policy_kwargs", {}) and "betas" in setting["policy_kwargs"]["optimizer_kwargs"]:
        kwargs = setting["policy_kwargs"]["optimizer_kwargs"]
        kwargs["betas"] = tuple(kwargs["betas"])
    model = ALGOS[algo]("MlpPolicy", env, seed=seed, **setting)
    returns, cpu = [], 0.0
    for k in range(steps // every):
        start = time.process_time()
        model.learn(every, reset_num_timesteps=k == 0)
        cpu += time.process_time() - start
        if isinstance(env, VecNormalize):
            env.training = False
        returns.append(round(evaluate(model, seed, env)))
        if isinstance(env, VecNormalize):
            env.training = True
    return returns, 1000 * cpu / steps


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("algo", choices=sorted(ALGOS))
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--steps", type=int, default=20000)
    parser.add_argument("--every", type=int, default=5000)
    parser.add_argument("--setting", default="{}", help="constructor arguments (JSON), plus vecnormalize / reward_scale")
    args = parser.parse_args()
    setting = json.loads(args.setting)
    finals = []
    for seed in args.seeds:
        returns, ms = run_seed(args.algo, seed, args.steps, args.every, setting)
        finals.append(returns[-1])
        print(f"{args.algo} seed {seed}: returns {returns} ({ms:.2f} CPU ms per training step)", flush=True)
    print(f"last evaluation over seeds: {np.mean(finals):.0f} +- {np.std(finals):.0f}")


if __name__ == "__main__":
    main()
