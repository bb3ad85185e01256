"""IRRL's default hyperparameters: the crowd task's settings with ``GNNPolicy``, AVG's with the other policies.

An argument left at ``None`` in :class:`~sb3_irrl.IRRL` takes the value of the table that matches its policy, so
``IRRL("GNNPolicy", env)`` on the residual crowd task uses the settings measured for it (``docs/results.md``),
while ``IRRL("MlpPolicy", env)`` keeps the published AVG settings (Vasan et al. 2024, "Deep Policy Gradient
Methods Without Batch Updates, Target Networks, or Replay Buffers", https://github.com/gauthamvasan/avg).
Policy keyword arguments are merged under the user's ``policy_kwargs`` (the user's entries win).
"""

import copy
from typing import Any

from stable_baselines3.common.utils import LinearSchedule

__all__ = ["AVG_DEFAULTS", "CROWD_DEFAULTS", "defaults_for", "merge_policy_kwargs"]

#: AVG's published defaults (MlpPolicy, MultiInputPolicy).
AVG_DEFAULTS: dict[str, Any] = {
    "learning_rate": 0.0087,
    "gamma": 0.99,
    "actor_learning_rate": 0.0063,
    "ent_coef": "auto_0.1",
    "noise_correlation": 0.0,
    "actor_averaging": 0.0,
    "residual_penalty": 0.0,
    "residual_penalty_mean_rate": 0.0,
    "likelihood_ratio_coef": 0.0,
    "likelihood_ratio_lambda": 0.0,
    "action_gradient_coef": 1.0,
    "advantage_centering": 0.0,
    "speed_excess_penalty": 0.0,
    "policy_kwargs": {},
}

#: The residual crowd-navigation settings (GNNPolicy): a slower actor than critic whose rate decays linearly to 0
#: over ``learn()``'s budget, Adam's usual momentum, a soft log-std bound, online input normalization, a critic whose
#: GATv2 readout cannot attend only to the robot, a weak L2 pull of the residual toward the base, an averaged actor
#: for deployment (over about 1,000 updates), and exploration offsets that last about an episode
#: (``noise_correlation=0.995``, ``gamma=0.995``) scored by the likelihood-ratio actor term through an episode-long
#: trace on centered advantages, next to the critic's action gradient (the paper's actor). The temperature starts
#: at 0.03 so that the exploration widens in the first ~100 episodes, while the slower actor (2e-4) keeps the wide
#: offsets from pushing it out of the slow-down it finds there; measured at
#: ``learn(30_000)`` on both pedestrian models: docs/results.md, "IRRL at its defaults".
CROWD_DEFAULTS: dict[str, Any] = {
    "learning_rate": 1e-3,
    "gamma": 0.995,
    "actor_learning_rate": LinearSchedule(2e-4, 0.0, 1.0),
    "ent_coef": "auto_0.03",
    "noise_correlation": 0.995,
    "actor_averaging": 1e-3,
    "residual_penalty": 0.01,
    "residual_penalty_mean_rate": 0.0,
    "likelihood_ratio_coef": 5.0,
    "likelihood_ratio_lambda": 0.99,
    "action_gradient_coef": 1.0,
    "advantage_centering": 1e-3,
    "speed_excess_penalty": 0.0,
    "policy_kwargs": {
        "log_std_init": -2.0,
        "log_std_min": -5.0,
        "log_std_max": 0.0,
        "log_std_bound": "tanh",
        "normalize_inputs": True,
        "clip_critic_action": True,
        "optimizer_kwargs": {"betas": (0.9, 0.999)},
        "features_extractor_kwargs": {"robot_skip": True, "robot_self_loop": False},
    },
}


def defaults_for(policy_class: type) -> dict[str, Any]:
    """
    :param policy_class: the IRRL policy class
    :return: the default table for it (a fresh copy)
    """
    from sb3_irrl.algorithms.irrl.policies import GNNPolicy

    table = CROWD_DEFAULTS if issubclass(policy_class, GNNPolicy) else AVG_DEFAULTS
    return copy.deepcopy(table)


def merge_policy_kwargs(defaults: dict[str, Any], given: dict[str, Any] | None) -> dict[str, Any]:
    """
    The user's ``policy_kwargs`` over the defaults, one level deep for dict values (``features_extractor_kwargs``,
    ``optimizer_kwargs``): ``dict(features_extractor_kwargs=dict(hidden_dim=64))`` keeps the other default keys.

    :param defaults: the default policy keyword arguments
    :param given: the user's, or None
    :return: the merged keyword arguments (a new dict)
    """
    merged = copy.deepcopy(defaults)
    for key, value in (given or {}).items():
        if isinstance(value, dict) and isinstance(merged.get(key), dict):
            merged[key] = {**merged[key], **value}
        else:
            merged[key] = value
    return merged
