"""The check that keeps NaN and inf out of a learner: a transition is refused before anything learns from it."""

from typing import Any

import numpy as np
import torch as th
from stable_baselines3.common.base_class import BaseAlgorithm

__all__ = ["check_finite", "require_env"]


def _all_finite(value: Any) -> bool:
    if isinstance(value, th.Tensor):
        return bool(th.isfinite(value).all())
    return bool(np.isfinite(value).all())


def check_finite(value: Any, what: str, algorithm: str, step: int) -> None:
    """
    Refuse a non-finite observation or reward before the learner uses it.

    The caller checks before it changes any learner state (weights, optimizer moments, temperature, running
    statistics), so that the model is left as it was and can keep learning from valid data.

    :param value: an array or tensor, or a dict of them (``Dict`` observations)
    :param what: what ``value`` is, for the message (``"observation"``, ``"next observation"``, ``"reward"``)
    :param algorithm: the algorithm's name, for the message
    :param step: the environment step that produced ``value`` (``num_timesteps``), for the message
    :raises ValueError: if ``value`` holds a NaN or an infinity
    """
    if isinstance(value, dict):
        for key, item in value.items():
            if not _all_finite(item):
                _refuse(f"{what}[{key!r}]", item, algorithm, step)
    elif not _all_finite(value):
        _refuse(what, value, algorithm, step)


def _refuse(what: str, value: Any, algorithm: str, step: int) -> None:
    raise ValueError(
        f"{algorithm}: the {what} at step {step} is not finite (NaN or inf): {value!r}. The transition was "
        "refused before any update, so the model is unchanged; the next learn() starts a new episode"
    )


def require_env(model: BaseAlgorithm) -> None:
    """
    Refuse to learn without an environment (e.g. a model loaded with ``env=None``).

    :param model: the algorithm
    :raises ValueError: if ``model`` has no environment
    """
    if model.env is None:
        name = type(model).__name__
        raise ValueError(
            f"{name}.learn() needs an environment and this model has none (loaded with env=None?): "
            f"pass env= to {name}.load() or call model.set_env(env) first"
        )
