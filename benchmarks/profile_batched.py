"""Where the time of a lockstep step of ``K`` batched IRRL learners goes, beside one IRRL learner's step.

The task of ``benchmarks/bench_batched.py`` (circle crossing, 5 ORCA pedestrians, SFM base, ``GNNPolicy``), one
thread. Each learner setup learns ``--steps`` steps under :mod:`cProfile`; the cumulative times of the functions
that make up a step are grouped into phases (ms per step; cProfile's own overhead inflates the Python-heavy
phases, so the shares matter more than the absolute numbers).

Run: ``python benchmarks/profile_batched.py [--ks 1,16 --steps 60]``; writes ``benchmarks/results/profile_batched.json``.
"""

import argparse
import cProfile
import json
import os
import pstats
import time
from typing import Any

import torch as th
from bench_batched import make_model

from sb3_irrl.algorithms.irrl import BatchedIRRL

#: phase -> the (file suffix, function name) of the functions whose cumulative time makes it
PHASES: dict[str, list[tuple[str, str]]] = {
    "environments (K env.step)": [("dummy_vec_env.py", "step_wait")],
    "observation to tensor + input statistics": [("irrl.py", "_act_inputs"), ("batched.py", "_act_inputs")],
    "  of which input statistics": [("normalization.py", "update"), ("batched.py", "_update_statistics")],
    "acting (all)": [("irrl.py", "_sample_action"), ("batched.py", "_act")],
    "transition bookkeeping (SB3 store, info buffer)": [
        ("off_policy_algorithm.py", "_store_transition"),
        ("base_class.py", "_update_info_buffer"),
    ],
    "update inputs (TD scale, next observation)": [("irrl.py", "_update_inputs")],
    "update (all)": [("functional.py", "irrl_update")],
    "update: backward passes": [("__init__.py", "grad")],
    "update: Adam": [("fast_adam.py", "step")],
    "update: weight averaging": [("~", "<built-in method torch._foreach_lerp_>")],
}
#: derived phase -> (the phase, the phases it holds that are taken out)
DERIVED = {
    "acting: actor forward (and the rest)": ("acting (all)", ["observation to tensor + input statistics"]),
    "update: forward passes (and the rest)": (
        "update (all)",
        ["update: backward passes", "update: Adam", "update: weight averaging"],
    ),
}


def profile(k: int, steps: int) -> dict[str, Any]:
    """ms per step of the phases of ``k`` batched learners (0: one plain IRRL learner)."""
    if k == 0:
        model = make_model(0)
        model.learn(20)

        def run() -> None:
            model.learn(steps, reset_num_timesteps=False)

    else:
        batched = BatchedIRRL.from_seeds(make_model, range(k))
        batched.learn(20)

        def run() -> None:
            batched.learn(steps, reset_num_timesteps=False)

    start = time.perf_counter()
    run()
    plain_ms = (time.perf_counter() - start) / steps * 1e3
    profiler = cProfile.Profile()
    profiler.enable()
    start = time.perf_counter()
    run()
    profiled_ms = (time.perf_counter() - start) / steps * 1e3
    profiler.disable()
    stats = pstats.Stats(profiler).stats  # type: ignore[attr-defined]
    phases: dict[str, float] = {}
    for phase, keys in PHASES.items():
        total = 0.0
        for (filename, _, name), (_, _, _, cumulative, _) in stats.items():
            if any(filename.endswith(suffix) and name == function for suffix, function in keys):
                total += cumulative
        phases[phase] = total / steps * 1e3
    for phase, (whole, parts) in DERIVED.items():
        phases[phase] = phases[whole] - sum(phases[part] for part in parts)
    step_ms = profiled_ms
    phases["other (SB3 loop, callbacks, Python)"] = step_ms - sum(
        phases[name]
        for name in (
            "environments (K env.step)",
            "acting (all)",
            "transition bookkeeping (SB3 store, info buffer)",
            "update inputs (TD scale, next observation)",
            "update (all)",
        )
    )
    return {"k": k, "ms_per_step": plain_ms, "profiled_ms_per_step": profiled_ms, "phases_ms": phases}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--ks", default="0,16", help="learners per batch (0: one plain IRRL learner)")
    parser.add_argument("--steps", type=int, default=60)
    parser.add_argument("--out", default=os.path.join(os.path.dirname(__file__), "results", "profile_batched.json"))
    args = parser.parse_args()
    th.set_num_threads(1)
    rows = [profile(int(k), args.steps) for k in args.ks.split(",")]
    names = [*PHASES, *DERIVED, "other (SB3 loop, callbacks, Python)"]
    print("| phase (ms/step, profiled) | " + " | ".join("one IRRL" if r["k"] == 0 else f"K={r['k']}" for r in rows) + " |")
    print("|---|" + "---|" * len(rows))
    print("| step, not profiled | " + " | ".join(f"{r['ms_per_step']:.1f}" for r in rows) + " |")
    print("| step, profiled | " + " | ".join(f"{r['profiled_ms_per_step']:.1f}" for r in rows) + " |")
    for name in names:
        print(f"| {name} | " + " | ".join(f"{r['phases_ms'][name]:.1f}" for r in rows) + " |")
    os.makedirs(os.path.dirname(args.out), exist_ok=True)
    with open(args.out, "w") as f:
        json.dump({"rows": rows, "steps": args.steps, "torch": th.__version__, "load_average": os.getloadavg()}, f, indent=2)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
