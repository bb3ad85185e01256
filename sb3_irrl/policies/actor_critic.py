"""Old location of :mod:`sb3_irrl.algorithms.irrl.actor_critic` (kept importable, resolved on first use)."""

from typing import Any

_MOVED = ["QCritic", "SquashedGaussianActor", "clip_norm_torch", "penultimate_normalize", "squashed_gaussian_log_prob"]


def __getattr__(name: str) -> Any:
    if name in _MOVED:
        from sb3_irrl.algorithms.irrl import actor_critic

        return getattr(actor_critic, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
