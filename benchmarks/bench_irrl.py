"""Wall time per environment step of IRRL against SB3 SAC, and IRRL's peak memory against training length.

Both algorithms learn on the same residual task (circle crossing, 5 ORCA pedestrians, SFM base controller,
:class:`sb3_irrl.wrappers.ResidualActionWrapper`) with the same networks: the GATv2 crowd encoder
(:class:`sb3_irrl.policies.GATv2Extractor`, ``hidden_dim`` wide, one layer) and ``net_arch`` hidden layers.

* ``irrl``: :class:`sb3_irrl.IRRL` with ``GNNPolicy`` at its defaults (one update per step on the latest
  transition; with the stabilisers: input normalization, averaged actor, soft log-std bound, sighted readout);
* ``irrl_paper``: the same with the stabilisers off (the paper's learner: plain readout, clamped log-std, no
  normalization, no averaging, no residual penalty, no likelihood-ratio term), side by side, to show what the
  stabilisers cost;
* ``sac``: stock SB3 SAC with its defaults (buffer 1e6, batch 256, twin critics, target networks) and
  ``MultiInputPolicy`` + ``GATv2Extractor`` (``include_base_action=True``, so it sees the base action too);
* ``--env pendulum`` runs the same comparison on Pendulum-v1 with ``MlpPolicy``.

One thread. The time per step includes acting, the environment step and the update (SB3's loop, Monitor and
callbacks included). The two algorithms are timed in interleaved blocks (the order alternates every round)
and the median of the block means is reported, which is robust to the preemptions of a shared machine. SAC is
warmed up past ``learning_starts`` and a full batch first. Target: IRRL <= 0.25 x SAC.

Peak memory: IRRL is trained for ``L`` and ``10 L`` steps, each in a fresh subprocess, and the peak resident
set size (``ru_maxrss``) is compared; it must not grow with training length (no buffer, no history).

Run: ``python benchmarks/bench_irrl.py [--env crowd|pendulum] [--rounds 8 --block 100 --mem-steps 500]``;
writes ``benchmarks/results/bench_irrl[_pendulum].json``.
"""

import argparse
import json
import os
import platform
import resource
import statistics
import subprocess
import sys
import time
from typing import Any

import gymnasium as gym
import torch as th
from stable_baselines3 import SAC
from stable_baselines3.common.base_class import BaseAlgorithm

import sb3_irrl
from sb3_irrl import IRRL


def make_env(name: str) -> gym.Env:
    """The benchmark environment (``crowd``: residual circle crossing with SFM base, ``pendulum``)."""
    if name == "pendulum":
        return gym.make("Pendulum-v1")
    from sb3_irrl.wrappers import ResidualActionWrapper

    return ResidualActionWrapper(gym.make("sb3_irrl/CircleCrossing-v0", human_policy="orca", n_humans=5), base_policy="sfm")


def make_model(algo: str, env_name: str, hidden_dim: int, net_arch: list[int], seed: int = 0) -> BaseAlgorithm:
    """IRRL or default SAC on the same networks."""
    env = make_env(env_name)
    if env_name == "pendulum":
        kwargs: dict[str, Any] = {"net_arch": net_arch}
        policy = "MlpPolicy"
    else:
        from sb3_irrl.policies import GATv2Extractor

        kwargs = {"net_arch": net_arch, "features_extractor_kwargs": {"hidden_dim": hidden_dim}}
        if algo == "sac":
            kwargs["features_extractor_class"] = GATv2Extractor
            kwargs["features_extractor_kwargs"]["include_base_action"] = True
        policy = "GNNPolicy" if algo.startswith("irrl") else "MultiInputPolicy"
    if algo == "irrl":
        return IRRL(policy, env, seed=seed, policy_kwargs=kwargs)
    if algo == "irrl_paper":
        kwargs.update(log_std_bound="clamp", normalize_inputs=False)
        if env_name != "pendulum":
            kwargs["features_extractor_kwargs"].update(robot_skip=False, robot_self_loop=True)
        off = {"actor_averaging": 0.0, "noise_correlation": 0.0, "residual_penalty": 0.0, "likelihood_ratio_coef": 0.0}
        return IRRL(policy, env, seed=seed, policy_kwargs=kwargs, **off)
    return SAC(policy, env, seed=seed, policy_kwargs=kwargs, device="cpu")


def time_block(model: BaseAlgorithm, steps: int) -> float:
    """Mean wall time per environment step (ms) of ``steps`` learning steps."""
    start = time.perf_counter()
    model.learn(steps, reset_num_timesteps=False)
    return (time.perf_counter() - start) / steps * 1e3


def peak_memory_child(env_name: str, steps: int, hidden_dim: int, net_arch: list[int]) -> None:
    """Subprocess entry: train IRRL for ``steps`` steps, print the peak RSS in MiB."""
    th.set_num_threads(1)
    model = make_model("irrl", env_name, hidden_dim, net_arch)
    model.learn(steps)
    print(json.dumps({"steps": steps, "peak_rss_mib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}))


def peak_memory(env_name: str, steps: int, hidden_dim: int, net_arch: list[int]) -> dict[str, float]:
    """Peak RSS of a fresh process that trains IRRL for ``steps`` steps."""
    arch = ",".join(map(str, net_arch))
    cmd = [sys.executable, __file__, "--child-steps", str(steps), "--env", env_name]
    cmd += ["--hidden-dim", str(hidden_dim), "--net-arch", arch]
    out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout.strip().splitlines()[-1]
    return json.loads(out)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--env", choices=["crowd", "pendulum"], default="crowd")
    parser.add_argument("--hidden-dim", type=int, default=128, help="GATv2 width (crowd)")
    parser.add_argument("--net-arch", type=str, default="256,256", help="hidden layers of actor and critic")
    parser.add_argument("--rounds", type=int, default=8)
    parser.add_argument("--block", type=int, default=100, help="steps per timed block")
    parser.add_argument("--mem-steps", type=int, default=500, help="L: peak memory after L and 10 L IRRL steps")
    parser.add_argument("--child-steps", type=int, default=0, help=argparse.SUPPRESS)
    args = parser.parse_args()
    net_arch = [int(w) for w in args.net_arch.split(",")]
    if args.child_steps:
        peak_memory_child(args.env, args.child_steps, args.hidden_dim, net_arch)
        return

    th.set_num_threads(1)
    algos = ("irrl", "irrl_paper", "sac")
    models = {algo: make_model(algo, args.env, args.hidden_dim, net_arch) for algo in algos}
    models["sac"].learn(300)  # past learning_starts (100) and a first full batch of 256
    models["irrl"].learn(100)
    models["irrl_paper"].learn(100)
    blocks: dict[str, list[float]] = {algo: [] for algo in algos}
    for round_ in range(args.rounds):
        order = algos if round_ % 2 == 0 else algos[::-1]
        for algo in order:
            blocks[algo].append(time_block(models[algo], args.block))
    irrl_ms, sac_ms = statistics.median(blocks["irrl"]), statistics.median(blocks["sac"])
    ratio = irrl_ms / sac_ms

    mem_short = peak_memory(args.env, args.mem_steps, args.hidden_dim, net_arch)
    mem_long = peak_memory(args.env, 10 * args.mem_steps, args.hidden_dim, net_arch)
    growth = mem_long["peak_rss_mib"] - mem_short["peak_rss_mib"]

    cpu = platform.processor() or platform.machine()
    print(f"env={args.env} hidden_dim={args.hidden_dim} net_arch={net_arch} threads=1 ({cpu})")
    print(f"{'algorithm':<34}{'ms / env step (median)':>24}{'blocks min-max':>20}")
    labels = (
        ("irrl", "IRRL (defaults)"),
        ("irrl_paper", "IRRL (stabilisers off)"),
        ("sac", "SB3 SAC (defaults, batch 256)"),
    )
    for algo, label in labels:
        print(f"{label:<34}{statistics.median(blocks[algo]):>24.2f}{min(blocks[algo]):>10.2f}-{max(blocks[algo]):.2f}")
    print(f"IRRL / SAC = {ratio:.3f}  (target <= 0.25: {'PASS' if ratio <= 0.25 else 'FAIL'})")
    paper_ms = statistics.median(blocks["irrl_paper"])
    print(f"IRRL defaults / stabilisers off = {irrl_ms / paper_ms:.3f}")
    print(
        f"IRRL peak RSS: {mem_short['peak_rss_mib']:.1f} MiB after {args.mem_steps} steps, "
        f"{mem_long['peak_rss_mib']:.1f} MiB after {10 * args.mem_steps} steps (growth {growth:+.1f} MiB)"
    )
    result = {
        "env": args.env,
        "hidden_dim": args.hidden_dim,
        "net_arch": net_arch,
        "threads": 1,
        "rounds": args.rounds,
        "block_steps": args.block,
        "irrl_ms_per_step": irrl_ms,
        "sac_ms_per_step": sac_ms,
        "irrl_blocks_ms": blocks["irrl"],
        "sac_blocks_ms": blocks["sac"],
        "irrl_stabilisers_off_ms_per_step": paper_ms,
        "irrl_stabilisers_off_blocks_ms": blocks["irrl_paper"],
        "ratio": ratio,
        "ratio_target": 0.25,
        "peak_rss_mib": {str(mem_short["steps"]): mem_short["peak_rss_mib"], str(mem_long["steps"]): mem_long["peak_rss_mib"]},
        "peak_rss_growth_mib": growth,
        "machine": platform.platform(),
        "cpu_count": os.cpu_count(),
        "torch": th.__version__,
        "sb3_irrl": sb3_irrl.__version__,
    }
    out_dir = os.path.join(os.path.dirname(os.path.abspath(__file__)), "results")
    os.makedirs(out_dir, exist_ok=True)
    name = "bench_irrl.json" if args.env == "crowd" else f"bench_irrl_{args.env}.json"
    with open(os.path.join(out_dir, name), "w") as file:
        json.dump(result, file, indent=2)


if __name__ == "__main__":
    main()
