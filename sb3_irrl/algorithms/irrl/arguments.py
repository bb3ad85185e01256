"""IRRL's argument checks: each value against its valid range, with a message naming the argument."""

import math
from typing import NamedTuple

__all__ = ["LearnerArguments", "check_learner_arguments", "parse_ent_coef"]


class LearnerArguments(NamedTuple):
    """The checked learner arguments of :class:`~sb3_irrl.algorithms.irrl.IRRL`, converted to plain numbers."""

    gamma: float
    critic_burn_in: int
    residual_penalty: float
    residual_penalty_mean_rate: float
    noise_correlation: float
    actor_averaging: float
    log_std_max_final: float | None
    likelihood_ratio_coef: float
    likelihood_ratio_lambda: float
    action_gradient_coef: float
    advantage_centering: float
    speed_excess_penalty: float


def check_learner_arguments(
    gamma: float,
    critic_burn_in: int,
    residual_penalty: float,
    residual_penalty_mean_rate: float,
    noise_correlation: float,
    actor_averaging: float,
    log_std_max_final: float | None,
    likelihood_ratio_coef: float = 0.0,
    likelihood_ratio_lambda: float = 0.0,
    action_gradient_coef: float = 1.0,
    advantage_centering: float = 0.0,
    speed_excess_penalty: float = 0.0,
) -> LearnerArguments:
    """
    Check IRRL's learner arguments (see :class:`~sb3_irrl.algorithms.irrl.IRRL` for their meaning).

    :return: the arguments as plain numbers
    :raises ValueError: naming the first argument outside its valid range
    """
    if not 0.0 <= gamma <= 1.0:
        raise ValueError(f"gamma must be in [0, 1], got {gamma}")
    if critic_burn_in < 0:
        raise ValueError(f"critic_burn_in must be >= 0, got {critic_burn_in}")
    if not (math.isfinite(residual_penalty) and residual_penalty >= 0.0):
        raise ValueError(f"residual_penalty must be a finite number >= 0, got {residual_penalty}")
    if not (math.isfinite(residual_penalty_mean_rate) and 0.0 <= residual_penalty_mean_rate <= 1.0):
        raise ValueError(f"residual_penalty_mean_rate must be in [0, 1], got {residual_penalty_mean_rate}")
    if not 0.0 <= noise_correlation < 1.0:
        raise ValueError(f"noise_correlation must be in [0, 1), got {noise_correlation}")
    if not 0.0 <= actor_averaging <= 1.0:
        raise ValueError(f"actor_averaging must be in [0, 1], got {actor_averaging}")
    if log_std_max_final is not None and not math.isfinite(log_std_max_final):
        raise ValueError(f"log_std_max_final must be a finite number or None, got {log_std_max_final}")
    if not (math.isfinite(likelihood_ratio_coef) and likelihood_ratio_coef >= 0.0):
        raise ValueError(f"likelihood_ratio_coef must be a finite number >= 0, got {likelihood_ratio_coef}")
    if not 0.0 <= likelihood_ratio_lambda < 1.0:
        raise ValueError(f"likelihood_ratio_lambda must be in [0, 1), got {likelihood_ratio_lambda}")
    if not (math.isfinite(action_gradient_coef) and action_gradient_coef >= 0.0):
        raise ValueError(f"action_gradient_coef must be a finite number >= 0, got {action_gradient_coef}")
    if action_gradient_coef == 0.0 and likelihood_ratio_coef == 0.0:
        raise ValueError(
            "action_gradient_coef and likelihood_ratio_coef are both 0: the actor would learn nothing from the critic"
        )
    if not (math.isfinite(advantage_centering) and 0.0 <= advantage_centering <= 1.0):
        raise ValueError(f"advantage_centering must be in [0, 1], got {advantage_centering}")
    if advantage_centering > 0.0 and likelihood_ratio_coef == 0.0:
        raise ValueError(
            "advantage_centering centers the likelihood-ratio term's advantages: it needs likelihood_ratio_coef > 0"
        )
    if not (math.isfinite(speed_excess_penalty) and speed_excess_penalty >= 0.0):
        raise ValueError(f"speed_excess_penalty must be a finite number >= 0, got {speed_excess_penalty}")
    return LearnerArguments(
        float(gamma),
        int(critic_burn_in),
        float(residual_penalty),
        float(residual_penalty_mean_rate),
        float(noise_correlation),
        float(actor_averaging),
        None if log_std_max_final is None else float(log_std_max_final),
        float(likelihood_ratio_coef),
        float(likelihood_ratio_lambda),
        float(action_gradient_coef),
        float(advantage_centering),
        float(speed_excess_penalty),
    )


def parse_ent_coef(ent_coef: str | float) -> tuple[bool, float]:
    """
    :param ent_coef: ``"auto"`` (learned from 1), ``"auto_<x>"`` (learned from ``x``) or a float (fixed)
    :return: whether the temperature is learned, and its initial (or fixed) value
    :raises ValueError: for another string, an initial value <= 0 or a fixed value < 0
    """
    if isinstance(ent_coef, str):
        if not ent_coef.startswith("auto"):
            raise ValueError(f"ent_coef must be 'auto', 'auto_<float>' or a float, got {ent_coef!r}")
        init_value = float(ent_coef.split("_")[1]) if "_" in ent_coef else 1.0
        if not init_value > 0.0:
            raise ValueError(f"The initial value of ent_coef must be > 0, got {init_value}")
        return True, init_value
    if not float(ent_coef) >= 0.0:
        raise ValueError(f"A fixed ent_coef must be >= 0, got {ent_coef}")
    return False, float(ent_coef)
