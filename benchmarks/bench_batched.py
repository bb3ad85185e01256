"""Wall time per lockstep step of ``K`` batched IRRL learners against ``K`` separate IRRL learners stepped in turn.

The task of ``benchmarks/bench_irrl.py``: circle crossing, 5 ORCA pedestrians, SFM base controller,
:class:`sb3_irrl.wrappers.ResidualActionWrapper`, ``GNNPolicy`` at its defaults. One thread.

* ``separate``: ``K`` :class:`sb3_irrl.IRRL` models, each learning a block of steps in turn (how ``K`` separate runs
  share one core); the time of one round is the sum over the ``K`` learners, per step;
* ``batched``: :class:`sb3_irrl.algorithms.irrl.BatchedIRRL` over the same ``K`` seeds, one lockstep step (``K``
  environment steps, one batched act and one batched update).

Both include acting, the environment steps and the updates (SB3's bookkeeping, Monitor). The two are timed in
interleaved blocks and the median of the block means is reported (robust to the preemptions of a shared
machine). ``speedup = separate / batched`` is the throughput gain; ``ratio_vs_one = batched(K) / separate(1)`` is
the cost of ``K`` batched learners in units of one learner.

The floor the learner state sets (``state_passes_ms``): at the defaults each update streams the stacked state of
every learner (weights, gradients, Adam moments, averaged actor, score trace: about 6.4 MiB per learner) through
the optimizer-side passes alone; once ``K`` learners' state outgrows the last-level cache these passes run at memory
bandwidth and grow linearly with ``K``, whatever the networks cost.

Peak memory: ``BatchedIRRL`` with ``K = 1`` and ``K = 16`` (and one plain IRRL) trained for ``--mem-steps`` steps,
each in a fresh subprocess (``ru_maxrss``).

Run: ``python benchmarks/bench_batched.py [--ks 1,4,8,16,32 --rounds 3 --block 40 --mem-steps 200]``; writes
``benchmarks/results/bench_batched.json``.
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

import sb3_irrl
from sb3_irrl import IRRL
from sb3_irrl.algorithms.irrl import BatchedIRRL


def make_model(seed: int) -> IRRL:
    """IRRL with ``GNNPolicy`` at its defaults on the residual circle-crossing task (5 ORCA pedestrians)."""
    from sb3_irrl.wrappers import ResidualActionWrapper

    env = ResidualActionWrapper(gym.make("sb3_irrl/CircleCrossing-v0", human_policy="orca", n_humans=5), base_policy="sfm")
    return IRRL("GNNPolicy", env, seed=seed)


def time_separate(models: list[IRRL], steps: int) -> float:
    """ms per step of all ``models`` (each learns ``steps`` steps in turn): the cost of one step of each."""
    start = time.perf_counter()
    for model in models:
        model.learn(steps, reset_num_timesteps=False)
    return (time.perf_counter() - start) / steps * 1e3


def time_batched(batched: BatchedIRRL, steps: int) -> float:
    """ms per lockstep step of ``batched``."""
    start = time.perf_counter()
    batched.learn(steps, reset_num_timesteps=False)
    return (time.perf_counter() - start) / steps * 1e3


def state_passes_ms(k: int, repeats: int = 15) -> tuple[float, float]:
    """
    The floor that the learner state sets on one batched update: the passes an IRRL update at the defaults makes
    over the stacked state of ``k`` learners, alone (no network): the score trace's decay and addition, the
    likelihood-ratio term added to the actor's gradients, the critic's TD scale, the fused Adam steps of actor and
    critic, the averaged actor's moving average. The caches are flushed before each timing (a 64 MiB pass), as the
    networks' own passes flush them in a real step.

    :return: the state's size [MiB] (weights, gradients, Adam moments, averaged actor, score trace) and the median
        time of those passes [ms]
    """
    model = make_model(0)
    actor_shapes = [tuple(p.shape) for p in model.actor.parameters()]
    critic_shapes = [tuple(p.shape) for p in model.critic.parameters()]

    def stacked(shapes: list[tuple[int, ...]]) -> list[th.Tensor]:
        return [th.randn(k, *shape) * 0.01 for shape in shapes]

    actor, critic = stacked(actor_shapes), stacked(critic_shapes)
    actor_grads, critic_grads = stacked(actor_shapes), stacked(critic_shapes)
    moments = [[th.zeros_like(p) for p in params] for params in (actor, actor, critic, critic)]
    average, trace = [p.clone() for p in actor], [th.zeros_like(p) for p in actor]
    steps = [[th.tensor(1.0) for _ in params] for params in (actor, critic)]
    flush = th.zeros(16 * 2**20)
    adam = {"beta1": 0.9, "beta2": 0.999, "weight_decay": 0.0, "eps": 1e-8, "amsgrad": False, "maximize": False}
    times = []
    for _ in range(repeats):
        flush.add_(1.0)
        start = time.perf_counter()
        th._foreach_mul_(trace, 0.792)
        th._foreach_add_(trace, actor_grads)
        th._foreach_add_(actor_grads, trace, alpha=0.1)
        th._foreach_mul_(critic_grads, 0.5)
        th._fused_adam_(actor, actor_grads, moments[0], moments[1], [], steps[0], lr=1e-4, **adam)
        th._fused_adam_(critic, critic_grads, moments[2], moments[3], [], steps[1], lr=1e-3, **adam)
        th._foreach_lerp_(average, actor, 1e-4)
        times.append((time.perf_counter() - start) * 1e3)
    n_actor = sum(p.numel() for p in actor)
    n_critic = sum(p.numel() for p in critic)
    size_mib = (6 * n_actor + 4 * n_critic) * 4 / 2**20
    return size_mib, statistics.median(times)


def peak_rss_mib() -> float:
    """This process's peak resident set size (``VmHWM``: unlike ``ru_maxrss`` it is not inherited through exec)."""
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) / 1024
    except OSError:
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def peak_memory_child(k: int, steps: int) -> None:
    """Subprocess entry: train ``K`` batched learners (``k = 0``: one plain IRRL) for ``steps``, print the peak RSS."""
    th.set_num_threads(1)
    if k == 0:
        make_model(0).learn(steps)
    else:
        BatchedIRRL.from_seeds(make_model, range(k)).learn(steps)
    print(json.dumps({"k": k, "steps": steps, "peak_rss_mib": peak_rss_mib()}))


def peak_memory(k: int, steps: int) -> dict[str, Any]:
    """Peak RSS of a fresh process that trains ``k`` batched learners (0: one plain IRRL) for ``steps`` steps."""
    cmd = [sys.executable, __file__, "--child-k", str(k), "--mem-steps", str(steps)]
    out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout.strip().splitlines()[-1]
    return json.loads(out)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--ks", type=str, default="1,4,8,16,32", help="numbers of learners")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--block", type=int, default=40, help="steps per timed block")
    parser.add_argument("--mem-steps", type=int, default=200, help="steps of the peak-memory runs")
    parser.add_argument("--child-k", type=int, default=-1, help=argparse.SUPPRESS)
    parser.add_argument("--out", type=str, default=os.path.join(os.path.dirname(__file__), "results", "bench_batched.json"))
    args = parser.parse_args()
    if args.child_k >= 0:
        peak_memory_child(args.child_k, args.mem_steps)
        return

    th.set_num_threads(1)
    rows = []
    for k in [int(x) for x in args.ks.split(",")]:
        separate = [make_model(seed) for seed in range(k)]
        batched = BatchedIRRL.from_seeds(make_model, range(k))
        time_separate(separate, 5)  # warm-up (first steps allocate the optimizer states)
        time_batched(batched, 5)
        times: dict[str, list[float]] = {"separate": [], "batched": []}
        for r in range(args.rounds):
            order = ("separate", "batched") if r % 2 == 0 else ("batched", "separate")
            for name in order:
                if name == "separate":
                    times[name].append(time_separate(separate, args.block))
                else:
                    times[name].append(time_batched(batched, args.block))
        row = {"k": k, **{f"{name}_ms": statistics.median(values) for name, values in times.items()}}
        row["speedup"] = row["separate_ms"] / row["batched_ms"]
        row["state_mib"], row["state_passes_ms"] = state_passes_ms(k)
        rows.append(row)
        print(
            f"K={k:3d}  separate {row['separate_ms']:8.2f} ms/step  batched {row['batched_ms']:8.2f} ms/step  "
            f"speedup {row['speedup']:5.2f}x",
            flush=True,
        )
        del separate, batched
    one = next((row["separate_ms"] for row in rows if row["k"] == 1), rows[0]["separate_ms"] / rows[0]["k"])
    for row in rows:
        row["ratio_vs_one"] = row["batched_ms"] / one
        row["batched_ms_per_learner"] = row["batched_ms"] / row["k"]
    memory = [peak_memory(k, args.mem_steps) for k in (0, 1, 16)]

    print(
        "\n| K | K separate (ms/round) | batched (ms/step) | batched / one learner | throughput gain "
        "| learner state (MiB) | its passes alone (ms) |"
    )
    print("|---|---|---|---|---|---|---|")
    for row in rows:
        print(
            f"| {row['k']} | {row['separate_ms']:.1f} | {row['batched_ms']:.1f} | {row['ratio_vs_one']:.2f}x | "
            f"{row['speedup']:.2f}x | {row['state_mib']:.1f} | {row['state_passes_ms']:.1f} |"
        )
    print(
        "\npeak RSS (MiB): "
        + ", ".join(f"{'one IRRL' if m['k'] == 0 else 'batched K=' + str(m['k'])} {m['peak_rss_mib']:.0f}" for m in memory)
    )
    result = {
        "rows": rows,
        "peak_memory": memory,
        "block": args.block,
        "rounds": args.rounds,
        "torch": th.__version__,
        "sb3_irrl": sb3_irrl.__version__,
        "machine": platform.processor() or platform.machine(),
        "load_average": os.getloadavg(),
    }
    os.makedirs(os.path.dirname(args.out), exist_ok=True)
    with open(args.out, "w") as f:
        json.dump(result, f, indent=2)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
