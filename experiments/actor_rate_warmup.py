"""
``batched_seeds.py`` with the actor's rate warmed up: it rises linearly from 0 to ``PEAK`` over the first ``W`` of
the budget, then falls linearly to 0 at its end (the defaults fall from the peak from the first step on).

Usage (the arguments after ``PEAK`` are ``batched_seeds.py``'s)::

    python experiments/actor_rate_warmup.py 0.1 3e-4 --human-policy orca --seeds 5-9 --steps 30000 --every 100 \
        --final-cases 500 --residual-stats --out experiments/results/irrl_temperature/actor_rate_warmup_orca

The schedule replaces whatever ``--hyperparams`` gives for ``actor_learning_rate``.
"""

import runpy
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import sb3_irrl.experiments.hyperparams as hyperparams


class WarmupThenLinear:
    """Actor rate of the progress remaining (1 at the start, 0 at the end): a linear ramp up, then a linear decay."""

    def __init__(self, peak: float, warmup_fraction: float):
        if not 0.0 < warmup_fraction < 1.0:
            raise ValueError(f"the warm-up fraction must lie in (0, 1), got {warmup_fraction}")
        self.peak = peak
        self.warmup_fraction = warmup_fraction

    def __call__(self, progress_remaining: float) -> float:
        done = 1.0 - progress_remaining
        if done < self.warmup_fraction:
            return self.peak * done / self.warmup_fraction
        return self.peak * progress_remaining / (1.0 - self.warmup_fraction)


def main() -> None:
    warmup_fraction, peak = float(sys.argv[1]), float(sys.argv[2])
    schedule = WarmupThenLinear(peak, warmup_fraction)
    parse = hyperparams.parse_schedules

    def parse_with_warmup(kwargs: Mapping[str, Any]) -> dict[str, Any]:  # batched_seeds.py imports it when it runs
        parsed = parse(kwargs)
        parsed["actor_learning_rate"] = schedule
        return parsed

    hyperparams.parse_schedules = parse_with_warmup  # type: ignore[assignment]
    sys.argv = ["batched_seeds.py", *sys.argv[3:]]
    runpy.run_path(str(Path(__file__).with_name("batched_seeds.py")), run_name="__main__")


if __name__ == "__main__":
    main()
