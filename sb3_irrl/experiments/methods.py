"""The methods of the paper's Table I: name -> how to build the model and its environments.

Hyperparameters come from the packaged rl-zoo3 files through
:func:`sb3_irrl.experiments.hyperparams.load_hyperparams` (one source of truth for ``sb3-irrl-zoo`` and
``sb3-irrl train/benchmark``). Every learning method except the ablation learns a residual on the SFM base
controller (``ResidualActionWrapper`` as configured in the zoo file); ``sfm`` is the base controller itself (no
training) and ``irrl_no_residual`` is the paper's ablation: IRRL's ``MultiInputPolicy`` on the plain
``CrowdNavEnv`` (no base action, the policy's action is the velocity command), with the same GATv2 crowd encoder
and the same hyperparameters as ``irrl``.
"""

from __future__ import annotations

import copy
import os
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from sb3_irrl.envs.task import HUMAN_POLICY_LABELS, check_human_policy

if TYPE_CHECKING:
    import gymnasium as gym
    from stable_baselines3.common.base_class import BaseAlgorithm
    from stable_baselines3.common.vec_env import VecNormalize

    from sb3_irrl.experiments.hyperparams import ZooHyperparams

__all__ = [
    "HUMAN_POLICY_LABELS",
    "METHODS",
    "Method",
    "NormalizedPolicy",
    "build_envs",
    "build_model",
    "check_human_policy",
    "check_method",
    "load_model",
    "normalize_stats_path",
]


@dataclass(frozen=True)
class Method:
    """One row of the table.

    :param name: key used on the command line and in file names
    :param label: row label of the table (the paper's wording)
    :param algo: zoo algorithm key whose config is used (``None``: no learning)
    :param residual: learns a residual on the SFM base (``ResidualActionWrapper``)
    :param group: ``"base"``, ``"buffer"`` (replay-buffer RL), ``"incremental"`` or ``"ablation"``
    """

    name: str
    label: str
    algo: str | None
    residual: bool
    group: str

    @property
    def learns(self) -> bool:
        """Whether the method trains a model (all but the base controller)."""
        return self.algo is not None


#: The methods in the paper's table order, then the ablation.
METHODS: dict[str, Method] = {
    m.name: m
    for m in (
        Method("sfm", "SFM (base policy)", None, False, "base"),
        Method("sac", "SAC (w/ buffer)", "sac", True, "buffer"),
        Method("td3", "TD3 (w/ buffer)", "td3", True, "buffer"),
        Method("ppo", "PPO (w/ buffer)", "ppo", True, "buffer"),
        Method("stream_ac", "Stream AC(λ) (w/o buffer)", "stream_ac", True, "incremental"),
        Method("sac1", "SAC-1 (w/o buffer)", "sac1", True, "incremental"),
        Method("td3_1", "TD3-1 (w/o buffer)", "td3_1", True, "incremental"),
        Method("irrl", "IRRL (w/o buffer)", "irrl", True, "incremental"),
        Method("irrl_no_residual", "IRRL w/o residual (ablation)", "irrl", False, "ablation"),
    )
}


def check_method(name: str) -> Method:
    """The :class:`Method` called ``name``; a clear ``ValueError`` for an unknown one."""
    if name not in METHODS:
        raise ValueError(f"unknown method {name!r}; choose from {', '.join(METHODS)}")
    return METHODS[name]


def _merge(base: dict[str, Any], overrides: Mapping[str, Any]) -> dict[str, Any]:
    """``base`` updated with ``overrides``; ``policy_kwargs`` dicts are merged key by key."""
    merged = dict(base)
    for key, value in overrides.items():
        if key == "policy_kwargs" and isinstance(value, Mapping) and isinstance(merged.get(key), Mapping):
            merged[key] = {**merged[key], **value}
        else:
            merged[key] = value
    return merged


def hyperparams(method: Method, human_policy: str, config: str | None = None) -> ZooHyperparams:
    """The zoo entry of ``method`` for ``human_policy`` (``config``: another YAML file in the zoo format)."""
    from sb3_irrl.experiments.hyperparams import load_hyperparams

    if method.algo is None:
        raise ValueError(f"method {method.name!r} does not learn: it has no hyperparameters")
    return load_hyperparams(method.algo, check_human_policy(human_policy), config=config)


def build_envs(
    method: Method,
    human_policy: str,
    *,
    config: str | None = None,
    wrapper_overrides: Mapping[str, Any] | None = None,
    hp: ZooHyperparams | None = None,
) -> gym.Env:
    """One environment of ``method`` (training or evaluation, without ``Monitor``): the zoo's residual env, the plain
    circle crossing for the ablation, the plain ``CrowdNavEnv(human_policy=human_policy, robot_visible=True)`` for ``sfm``.

    :param method: the method
    :param human_policy: ``"sfm"`` or ``"orca"``
    :param config: zoo YAML file replacing the packaged one
    :param wrapper_overrides: replace residual-wrapper arguments (e.g. ``residual_scale``)
    :param hp: the run's zoo entry, already read (default: read it from ``config``)
    """
    import gymnasium as gym

    check_human_policy(human_policy)
    if method.algo is None:
        from sb3_irrl.envs import CrowdNavEnv

        return CrowdNavEnv(human_policy=human_policy, robot_visible=True)  # type: ignore[arg-type]
    if hp is None:
        hp = hyperparams(method, human_policy, config)
    if method.residual:
        return hp.make_env(dict(wrapper_overrides or {}))
    if wrapper_overrides:
        raise ValueError(
            f"method {method.name!r} has no residual wrapper: wrapper overrides {dict(wrapper_overrides)} make no sense"
        )
    return gym.make(hp.env_id, **hp.env_kwargs)


def build_model(
    method: Method,
    env: Any,
    *,
    human_policy: str,
    seed: int,
    config: str | None = None,
    overrides: Mapping[str, Any] | None = None,
    tensorboard_log: str | None = None,
    verbose: int = 0,
    hp: ZooHyperparams | None = None,
) -> BaseAlgorithm:
    """A fresh model of ``method`` on ``env`` with the zoo's hyperparameters.

    :param method: a learning method
    :param env: the (Monitor-wrapped, possibly vectorised) training environment
    :param human_policy: ``"sfm"`` or ``"orca"`` (selects the zoo entry)
    :param seed: random seed
    :param config: zoo YAML file replacing the packaged one
    :param overrides: constructor arguments replacing those of the config (``policy_kwargs`` merged key by key;
        learning rates may be rl-zoo3's ``"lin_<v>"`` schedules)
    :param tensorboard_log: TensorBoard folder or ``None``
    :param verbose: SB3 verbosity
    :param hp: the run's zoo entry, already read (default: read it from ``config``)
    """
    from sb3_irrl.experiments.hyperparams import parse_schedules

    if hp is None:
        hp = hyperparams(method, human_policy, config)
    kwargs = _merge(hp.model_kwargs(), parse_schedules(overrides or {}))  # "lin_<v>" as in the zoo files
    kwargs["policy_kwargs"] = copy.deepcopy(kwargs.get("policy_kwargs") or {})  # SB3 extends the dict it is given
    policy: Any = hp.policy
    if not method.residual:
        # The paper's ablation: same learner and crowd encoder, no base controller (the action is the command).
        from sb3_irrl.policies import GATv2Extractor

        policy = "MultiInputPolicy"
        kwargs["policy_kwargs"].setdefault("features_extractor_class", GATv2Extractor)
    if "device" not in kwargs:
        kwargs["device"] = "cpu"  # small networks, batch-of-one updates: the CPU is fastest
    return hp.algo_class(policy, env, seed=seed, tensorboard_log=tensorboard_log, verbose=verbose, **kwargs)


class NormalizedPolicy:
    """A model whose observations are normalised by frozen ``VecNormalize`` statistics (for evaluation).

    :param model: the trained model
    :param vec_normalize: the training ``VecNormalize`` (its statistics are used, never updated)
    """

    def __init__(self, model: Any, vec_normalize: VecNormalize) -> None:
        self.model = model
        self.vec_normalize = vec_normalize

    def predict(
        self,
        observation: Any,
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, Any]:
        """SB3's ``predict`` on the normalised observation."""
        return self.model.predict(
            self.vec_normalize.normalize_obs(observation),
            state=state,
            episode_start=episode_start,
            deterministic=deterministic,
        )


def normalize_stats_path(model_path: str) -> str:
    """Where the ``VecNormalize`` statistics of a model file live: ``model.zip`` -> ``model_vecnormalize.pkl``."""
    stem = model_path[:-4] if model_path.endswith(".zip") else model_path
    return stem + "_vecnormalize.pkl"


def load_model(method: Method, path: str, device: str = "cpu") -> Any:
    """Load a model saved by a run of ``method`` (and its ``VecNormalize`` statistics when the run normalised).

    :param method: the method that trained it
    :param path: the ``.zip`` file
    :param device: torch device
    :return: the model, or a :class:`NormalizedPolicy` around it
    """
    from sb3_irrl.algorithms.stock import ALGORITHMS

    if method.algo is None:
        raise ValueError(f"method {method.name!r} does not learn: there is no model to load")
    if not os.path.isfile(path):
        raise ValueError(f"model file {path!r} does not exist")
    model = ALGORITHMS[method.algo].load(path, device=device)
    stats = normalize_stats_path(path)
    if os.path.isfile(stats):
        import pickle

        with open(stats, "rb") as file:
            vec_normalize = pickle.load(file)
        vec_normalize.training = False
        vec_normalize.norm_reward = False
        return NormalizedPolicy(model, vec_normalize)
    return model
