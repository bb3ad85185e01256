"""The matrix products of a lockstep step of ``K`` batched IRRL learners against one IRRL learner's.

The task of ``benchmarks/bench_batched.py`` (circle crossing, 5 ORCA pedestrians, SFM base, ``GNNPolicy``), one
thread. Each setup learns ``--steps`` steps under :mod:`torch.profiler` with FLOP counting; the table gives, per
step, the calls, the self time and the floating-point work of the matrix-product ops (``mm``, ``addmm``, ``bmm``),
and the time of the whole step (all ops' self time). Batching amortises the per-op cost of the framework, not the
products: each learner multiplies its own weights by one to four rows, so the work grows with ``K`` and the
weights are read once per product, from memory once ``K`` learners' weights outgrow the cache. The product time of
``K`` learners against ``K`` times one learner's is the floor that no saving elsewhere in the step can lower.

Run: ``python benchmarks/bench_batched_matmul.py [--ks 16 --steps 30]``; writes
``benchmarks/results/bench_batched_matmul.json``.
"""

import argparse
import json
import os
from typing import Any

import torch as th
from bench_batched import make_model
from torch.profiler import ProfilerActivity, profile

from sb3_irrl.algorithms.irrl import BatchedIRRL

#: the matrix-product ops (dense layers reach them through ``linear`` / ``matmul``, which add no work of their own)
PRODUCT_OPS = ("aten::mm", "aten::addmm", "aten::bmm")


def profile_steps(k: int, steps: int, warmup: int = 30) -> dict[str, Any]:
    """Learn ``warmup`` steps, then ``steps`` under the profiler; ``k = 0``: one plain IRRL learner."""
    learner: Any = make_model(0) if k == 0 else BatchedIRRL([make_model(seed) for seed in range(k)])
    learner.learn(warmup)
    with profile(activities=[ProfilerActivity.CPU], with_flops=True) as prof:
        learner.learn(steps, reset_num_timesteps=False)
    events = prof.key_averages()
    products = [event for event in events if event.key in PRODUCT_OPS]
    return {
        "k": k,
        "steps": steps,
        "step_ms": sum(event.self_cpu_time_total for event in events) / 1e3 / steps,
        "product_ms": sum(event.self_cpu_time_total for event in products) / 1e3 / steps,
        "product_calls": sum(event.count for event in products) / steps,
        "product_mflop": sum(event.flops for event in products) / 1e6 / steps,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ks", default="16", help="learners per batch, besides one plain IRRL learner")
    parser.add_argument("--steps", type=int, default=30)
    parser.add_argument("--out", default=os.path.join(os.path.dirname(__file__), "results", "bench_batched_matmul.json"))
    args = parser.parse_args()
    th.set_num_threads(1)
    one = profile_steps(0, args.steps * 4)
    rows = [one] + [profile_steps(int(k), args.steps) for k in args.ks.split(",")]
    print("| learners | step (ms, profiled) | products per step | their time (ms) | their work (MFLOP) | GFLOP/s |")
    print("|---|---|---|---|---|---|")
    for row in rows:
        name = "one IRRL" if row["k"] == 0 else f"BatchedIRRL K = {row['k']}"
        print(
            f"| {name} | {row['step_ms']:.1f} | {row['product_calls']:.0f} | {row['product_ms']:.2f} | "
            f"{row['product_mflop']:.1f} | {row['product_mflop'] / row['product_ms']:.1f} |"
        )
    for row in rows[1:]:
        k = row["k"]
        row["product_ms_vs_k_separate"] = row["product_ms"] / (k * one["product_ms"])
        row["product_ms_vs_one_step"] = row["product_ms"] / one["step_ms"]
        print(
            f"K = {k}: products {row['product_ms_vs_k_separate']:.2f}x the time of {k} learners' products, "
            f"{row['product_ms_vs_one_step']:.2f}x one learner's whole step"
        )
    os.makedirs(os.path.dirname(args.out), exist_ok=True)
    with open(args.out, "w") as handle:
        json.dump({"rows": rows, "torch": th.__version__, "load_average": os.getloadavg()}, handle, indent=1)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
