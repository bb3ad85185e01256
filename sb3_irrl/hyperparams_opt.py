"""
rl-zoo3 hyperparameter search (``sb3-irrl-zoo train -optimize``) for IRRL, SAC1, TD3_1 and StreamAC.

rl-zoo3 looks up a sampler per ``--algo`` in ``rl_zoo3.hyperparams_opt.HYPERPARAMS_SAMPLER`` (it draws the constructor
arguments of one trial) and a converter in ``HYPERPARAMS_CONVERTER`` (it turns a stored trial's parameters back into
constructor arguments, for ``--trial-id``). :func:`register_samplers` adds :data:`SAMPLERS` and :data:`CONVERTERS`
there, as :func:`sb3_irrl.zoo.register_algos` adds the algorithms to ``rl_zoo3.ALGOS``.

Each sampler draws the trial's raw parameters with Optuna (the names stored in the study) and converts them with the
algorithm's converter, so a search and a ``--trial-id`` replay build the same model:

============= =====================================================================================================
``--algo``    searched
============= =====================================================================================================
``irrl``      critic ``learning_rate``, ``actor_learning_rate``, initial entropy coefficient (``ent_coef="auto_<v>"``),
              ``ent_coef_learning_rate``, network width (``net_arch``)
``sac1``      ``learning_rate``, initial entropy coefficient (``ent_coef="auto_<v>"``), ``tau``, network width
``td3_1``     ``learning_rate``, ``exploration_noise_std``, ``tau``, network width
``stream_ac`` ObGD ``learning_rate``, ``trace_lambda``, ``kappa_policy``, ``kappa_value``, ``ent_coef``, network width
============= =====================================================================================================

On a residual task (the env's ``env_wrapper`` holds :class:`~sb3_irrl.wrappers.ResidualActionWrapper`) the residual
bound ``residual_scale`` is searched as well. It is a wrapper argument, not a constructor argument, so rl-zoo3's
sampler interface cannot set it: :class:`TuningExperimentManager` (the ``ExperimentManager`` that
``sb3-irrl-zoo train`` runs) draws it when it builds a trial's environments, training and evaluation alike, and puts
a stored trial's value back into the wrapper for ``--trial-id``.

The sampled ``policy_kwargs`` (``net_arch``) replaces the config's ``policy_kwargs``, as rl-zoo3's own samplers do;
IRRL merges it with its policy defaults (:func:`sb3_irrl.algorithms.irrl.defaults.merge_policy_kwargs`).

This module needs rl-zoo3 (and Optuna, which it installs): only :func:`sb3_irrl.zoo.main` imports it.
"""

from __future__ import annotations

import copy
from collections.abc import Callable
from typing import Any

import optuna
from rl_zoo3 import hyperparams_opt
from rl_zoo3.exp_manager import ExperimentManager
from rl_zoo3.utils import get_wrapper_class
from stable_baselines3.common.vec_env import VecEnv

__all__ = [
    "CONVERTERS",
    "NET_ARCHS",
    "RESIDUAL_SCALE_RANGE",
    "SAMPLERS",
    "TuningExperimentManager",
    "convert_irrl_params",
    "convert_sac1_params",
    "convert_stream_ac_params",
    "convert_td3_1_params",
    "register_samplers",
    "sample_irrl_params",
    "sample_residual_scale",
    "sample_sac1_params",
    "sample_stream_ac_params",
    "sample_td3_1_params",
]

#: The hidden widths a trial chooses from (the categorical ``net_arch`` parameter), for every network of the policy.
NET_ARCHS: dict[str, list[int]] = {"small": [64, 64], "medium": [256, 256], "big": [400, 300]}
#: The range of the searched residual bound (action units, m/s): below 0.1 the residual barely moves the base
#: controller; at the preferred speed (1 m/s) IRRL's success fell to 0 (docs/results.md).
RESIDUAL_SCALE_RANGE = (0.1, 0.6)
_RESIDUAL_WRAPPER = "sb3_irrl.wrappers.ResidualActionWrapper"

Sampler = Callable[[optuna.Trial, int, int, dict], dict[str, Any]]
Converter = Callable[[dict[str, Any]], dict[str, Any]]


def _policy_kwargs(params: dict[str, Any]) -> dict[str, Any]:
    return {"net_arch": list(NET_ARCHS[params["net_arch"]])}


def convert_irrl_params(params: dict[str, Any]) -> dict[str, Any]:
    """
    IRRL's constructor arguments from a trial's parameters (those of :func:`sample_irrl_params`).

    :param params: the trial's parameters (``trial.params``); ``residual_scale`` is not a constructor argument and
        is left out
    :return: keyword arguments of :class:`sb3_irrl.IRRL`
    """
    return {
        "learning_rate": params["learning_rate"],
        "actor_learning_rate": params["actor_learning_rate"],
        "ent_coef": f"auto_{params['ent_coef_init']}",
        "ent_coef_learning_rate": params["ent_coef_learning_rate"],
        "policy_kwargs": _policy_kwargs(params),
    }


def convert_sac1_params(params: dict[str, Any]) -> dict[str, Any]:
    """
    SAC1's constructor arguments from a trial's parameters (those of :func:`sample_sac1_params`).

    :param params: the trial's parameters
    :return: keyword arguments of :class:`sb3_irrl.SAC1`
    """
    return {
        "learning_rate": params["learning_rate"],
        "ent_coef": f"auto_{params['ent_coef_init']}",
        "tau": params["tau"],
        "policy_kwargs": _policy_kwargs(params),
    }


def convert_td3_1_params(params: dict[str, Any]) -> dict[str, Any]:
    """
    TD3_1's constructor arguments from a trial's parameters (those of :func:`sample_td3_1_params`).

    :param params: the trial's parameters
    :return: keyword arguments of :class:`sb3_irrl.TD3_1`
    """
    return {
        "learning_rate": params["learning_rate"],
        "exploration_noise_std": params["exploration_noise_std"],
        "tau": params["tau"],
        "policy_kwargs": _policy_kwargs(params),
    }


def convert_stream_ac_params(params: dict[str, Any]) -> dict[str, Any]:
    """
    StreamAC's constructor arguments from a trial's parameters (those of :func:`sample_stream_ac_params`).

    :param params: the trial's parameters
    :return: keyword arguments of :class:`sb3_irrl.StreamAC`
    """
    return {
        "learning_rate": params["learning_rate"],
        "trace_lambda": params["trace_lambda"],
        "kappa_policy": params["kappa_policy"],
        "kappa_value": params["kappa_value"],
        "ent_coef": params["ent_coef"],
        "policy_kwargs": _policy_kwargs(params),
    }


def _suggest_net_arch(trial: optuna.Trial) -> None:
    trial.suggest_categorical("net_arch", list(NET_ARCHS))


def sample_irrl_params(trial: optuna.Trial, n_actions: int, n_envs: int, additional_args: dict) -> dict[str, Any]:
    """
    Draw IRRL's hyperparameters for one trial (rl-zoo3's sampler signature).

    :param trial: the Optuna trial
    :param n_actions: size of the action space (unused)
    :param n_envs: number of environments (unused: IRRL learns from one stream)
    :param additional_args: rl-zoo3's extra arguments (unused)
    :return: keyword arguments of :class:`sb3_irrl.IRRL`
    """
    trial.suggest_float("learning_rate", 1e-4, 3e-3, log=True)
    trial.suggest_float("actor_learning_rate", 3e-5, 1e-3, log=True)
    trial.suggest_float("ent_coef_init", 1e-3, 0.1, log=True)
    trial.suggest_float("ent_coef_learning_rate", 1e-4, 3e-3, log=True)
    _suggest_net_arch(trial)
    return convert_irrl_params(trial.params)


def sample_sac1_params(trial: optuna.Trial, n_actions: int, n_envs: int, additional_args: dict) -> dict[str, Any]:
    """
    Draw SAC1's hyperparameters for one trial (rl-zoo3's sampler signature).

    :param trial: the Optuna trial
    :param n_actions: size of the action space (unused)
    :param n_envs: number of environments (unused)
    :param additional_args: rl-zoo3's extra arguments (unused)
    :return: keyword arguments of :class:`sb3_irrl.SAC1`
    """
    trial.suggest_float("learning_rate", 3e-5, 3e-3, log=True)
    trial.suggest_float("ent_coef_init", 1e-3, 0.3, log=True)
    trial.suggest_float("tau", 1e-3, 0.05, log=True)
    _suggest_net_arch(trial)
    return convert_sac1_params(trial.params)


def sample_td3_1_params(trial: optuna.Trial, n_actions: int, n_envs: int, additional_args: dict) -> dict[str, Any]:
    """
    Draw TD3_1's hyperparameters for one trial (rl-zoo3's sampler signature).

    :param trial: the Optuna trial
    :param n_actions: size of the action space (unused)
    :param n_envs: number of environments (unused)
    :param additional_args: rl-zoo3's extra arguments (unused)
    :return: keyword arguments of :class:`sb3_irrl.TD3_1`
    """
    trial.suggest_float("learning_rate", 3e-5, 3e-3, log=True)
    trial.suggest_float("exploration_noise_std", 0.02, 0.5, log=True)
    trial.suggest_float("tau", 1e-3, 0.05, log=True)
    _suggest_net_arch(trial)
    return convert_td3_1_params(trial.params)


def sample_stream_ac_params(trial: optuna.Trial, n_actions: int, n_envs: int, additional_args: dict) -> dict[str, Any]:
    """
    Draw StreamAC's hyperparameters for one trial (rl-zoo3's sampler signature).

    :param trial: the Optuna trial
    :param n_actions: size of the action space (unused)
    :param n_envs: number of environments (unused)
    :param additional_args: rl-zoo3's extra arguments (unused)
    :return: keyword arguments of :class:`sb3_irrl.StreamAC`
    """
    # ObGD's step size is a bound on the effective step, not Adam's rate: the reference uses 1.0
    trial.suggest_float("learning_rate", 0.1, 3.0, log=True)
    trial.suggest_float("trace_lambda", 0.5, 0.99)
    trial.suggest_float("kappa_policy", 1.0, 5.0)
    trial.suggest_float("kappa_value", 1.0, 5.0)
    trial.suggest_float("ent_coef", 1e-3, 0.1, log=True)
    _suggest_net_arch(trial)
    return convert_stream_ac_params(trial.params)


def sample_residual_scale(trial: optuna.Trial) -> float:
    """
    Draw the residual bound of one trial (Optuna returns the same value when a trial asks again).

    :param trial: the Optuna trial
    :return: ``residual_scale`` in :data:`RESIDUAL_SCALE_RANGE`
    """
    return trial.suggest_float("residual_scale", *RESIDUAL_SCALE_RANGE)


#: ``--algo`` name -> sampler, added to ``rl_zoo3.hyperparams_opt.HYPERPARAMS_SAMPLER``.
SAMPLERS: dict[str, Sampler] = {
    "irrl": sample_irrl_params,
    "sac1": sample_sac1_params,
    "td3_1": sample_td3_1_params,
    "stream_ac": sample_stream_ac_params,
}
#: ``--algo`` name -> converter, added to ``rl_zoo3.hyperparams_opt.HYPERPARAMS_CONVERTER``.
CONVERTERS: dict[str, Converter] = {
    "irrl": convert_irrl_params,
    "sac1": convert_sac1_params,
    "td3_1": convert_td3_1_params,
    "stream_ac": convert_stream_ac_params,
}


def register_samplers() -> None:
    """Add :data:`SAMPLERS` and :data:`CONVERTERS` to rl-zoo3's tables (what ``train -optimize`` reads)."""
    hyperparams_opt.HYPERPARAMS_SAMPLER.update(SAMPLERS)
    hyperparams_opt.HYPERPARAMS_CONVERTER.update(CONVERTERS)


def _with_residual_scale(env_wrapper: Any, residual_scale: float) -> Any:
    """A copy of an ``env_wrapper`` entry with ``residual_scale`` set on its residual wrapper (unchanged if none)."""
    entries = copy.deepcopy(env_wrapper if isinstance(env_wrapper, list) else [env_wrapper])
    for index, entry in enumerate(entries):
        if entry == _RESIDUAL_WRAPPER:
            entries[index] = {_RESIDUAL_WRAPPER: {"residual_scale": residual_scale}}
        elif isinstance(entry, dict) and _RESIDUAL_WRAPPER in entry:
            entry[_RESIDUAL_WRAPPER] = {**(entry[_RESIDUAL_WRAPPER] or {}), "residual_scale": residual_scale}
    return entries


def _is_residual(env_wrapper: Any) -> bool:
    entries = env_wrapper if isinstance(env_wrapper, list) else [env_wrapper]
    return any(entry == _RESIDUAL_WRAPPER or (isinstance(entry, dict) and _RESIDUAL_WRAPPER in entry) for entry in entries)


class TuningExperimentManager(ExperimentManager):
    """
    The ``ExperimentManager`` ``sb3-irrl-zoo train`` runs: rl-zoo3's, plus the residual bound of a residual task.
    During a search it draws ``residual_scale`` (:func:`sample_residual_scale`) for the residual wrapper of every
    environment of a trial (training and evaluation); with ``--trial-id`` it puts the stored trial's value into the
    wrapper. Everything else is rl-zoo3's.
    """

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        self._env_wrapper_spec: Any = None
        self._trial: optuna.Trial | None = None
        super().__init__(*args, **kwargs)

    def read_hyperparameters(self) -> tuple[dict[str, Any], dict[str, Any]]:
        hyperparams, saved_hyperparams = super().read_hyperparameters()
        # --trial-id: rl-zoo3 applied the converted constructor arguments (under the same condition, so trial 0 is
        # skipped by both); the residual bound belongs to the wrapper
        if self.storage and self.study_name and self.trial_id and "env_wrapper" in hyperparams:
            params = self.load_trial(self.storage, self.study_name, self.trial_id, convert=False)
            if "residual_scale" in params:
                hyperparams["env_wrapper"] = _with_residual_scale(hyperparams["env_wrapper"], params["residual_scale"])
                saved_hyperparams["env_wrapper"] = hyperparams["env_wrapper"]
        return hyperparams, saved_hyperparams

    def _preprocess_hyperparams(self, hyperparams: dict[str, Any]) -> Any:
        # rl-zoo3 keeps only the built wrapper function; a trial rebuilds it from the entry with its own bound
        self._env_wrapper_spec = copy.deepcopy(hyperparams.get("env_wrapper"))
        return super()._preprocess_hyperparams(hyperparams)

    def objective(self, trial: optuna.Trial) -> float:
        self._trial = trial
        try:
            return super().objective(trial)
        finally:
            self._trial = None

    def create_envs(self, n_envs: int, eval_env: bool = False, no_log: bool = False) -> VecEnv:
        if self._trial is None or self._env_wrapper_spec is None or not _is_residual(self._env_wrapper_spec):
            return super().create_envs(n_envs, eval_env=eval_env, no_log=no_log)
        saved_wrapper = self.env_wrapper
        spec = _with_residual_scale(self._env_wrapper_spec, sample_residual_scale(self._trial))
        self.env_wrapper = get_wrapper_class({"env_wrapper": spec})
        try:
            return super().create_envs(n_envs, eval_env=eval_env, no_log=no_log)
        finally:
            self.env_wrapper = saved_wrapper
