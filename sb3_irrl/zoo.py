"""
rl-zoo3 for sb3_irrl: the ``sb3-irrl-zoo`` entry point and the packaged hyperparameter files.

The entry point follows the pattern the rl-zoo3 maintainers recommend for plugins (rl-baselines3-zoo#384, what
sbx does): add the algorithms to ``rl_zoo3.ALGOS``, then hand over to ``rl_zoo3.cli.main``. ``train``, ``enjoy``,
``plot_train``, ``plot_from_file`` and ``all_plots`` are rl-zoo3's own scripts, unchanged::

    sb3-irrl-zoo train --algo irrl --env sb3_irrl/CircleCrossingSFM-v0 --seed 0
    sb3-irrl-zoo enjoy --algo irrl --env sb3_irrl/CircleCrossingSFM-v0 -f logs/ -n 400
    sb3-irrl-zoo plot_train --algo irrl --env sb3_irrl/CircleCrossingSFM-v0 -f logs/
    python -m sb3_irrl.zoo all_plots --algo irrl sac1 --env sb3_irrl/CircleCrossingSFM-v0 -f logs/

Conveniences, each skipped when the user says otherwise:

* ``train`` without ``-conf/--conf-file`` reads the packaged config of the algorithm
  (:func:`config_path`), for ``irrl``, ``sac1``, ``td3_1``, ``stream_ac`` always, for ``sac``, ``td3``, ``ppo``
  only when the environment has an entry there (``--algo sac --env Pendulum-v1`` keeps rl-zoo3's own file);
* ``enjoy`` on a sb3_irrl environment gets ``--no-render``: the simulator renders ``rgb_array`` only; rl-zoo3
  would ask for ``render_mode="human"`` (gymnasium's ``HumanRendering`` window, which needs pygame);
* ``train -optimize`` works for ``irrl``, ``sac1``, ``td3_1``, ``stream_ac``: their Optuna samplers
  (:mod:`sb3_irrl.hyperparams_opt`) are added to rl-zoo3's, and ``train`` runs
  :class:`~sb3_irrl.hyperparams_opt.TuningExperimentManager`, which also searches the residual bound;
* ``plot_train`` / ``all_plots`` match ``--env`` against the log folder names, which rl-zoo3 spells
  ``sb3_irrl-CircleCrossingSFM-v0_1``: a registered ``sb3_irrl/...`` id is rewritten to that spelling, so the
  same ``--env`` works for every script.

:func:`~sb3_irrl.experiments.hyperparams.load_hyperparams` parses the same YAML files without rl-zoo3
(:mod:`sb3_irrl.experiments.hyperparams`, re-exported here with the policy and algorithm classes the configs name).

rl-zoo3 is an optional dependency (``pip install sb3_irrl[zoo]``); only :func:`main` imports it.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

import gymnasium as gym
import yaml

from sb3_irrl.algorithms.stock import ALGORITHMS, ZooPPO, ZooSAC, ZooTD3
from sb3_irrl.envs import ENV_IDS
from sb3_irrl.experiments.hyperparams import ZooHyperparams, config_path, load_hyperparams, make_env
from sb3_irrl.policies.residual_start import GNNActorCriticPolicy

__all__ = [
    "ENV_IDS",
    "ZOO_ALGOS",
    "ZOO_SCRIPTS",
    "GNNActorCriticPolicy",
    "ZooHyperparams",
    "ZooPPO",
    "ZooSAC",
    "ZooTD3",
    "config_path",
    "load_hyperparams",
    "main",
    "make_env",
    "register_algos",
]

#: The algorithms the zoo entry point registers (``--algo`` name -> class); sac/td3/ppo replace rl-zoo3's stock
#: entries by subclasses that only add the ``"GNNPolicy"`` alias.
ZOO_ALGOS = ALGORITHMS
_OWN_ALGOS = ("irrl", "sac1", "td3_1", "stream_ac")
#: rl-zoo3's scripts (``rl_zoo3.cli``).
ZOO_SCRIPTS = ("train", "enjoy", "plot_train", "plot_from_file", "all_plots")


def register_algos() -> None:
    """
    Add :data:`ZOO_ALGOS` to ``rl_zoo3.ALGOS`` (the dict every rl-zoo3 script reads ``--algo`` from), and the
    hyperparameter samplers of ``irrl``, ``sac1``, ``td3_1``, ``stream_ac`` to rl-zoo3's sampler and converter tables
    (:mod:`sb3_irrl.hyperparams_opt`, what ``train -optimize`` and ``--trial-id`` read).
    """
    import rl_zoo3

    from sb3_irrl.hyperparams_opt import register_samplers

    rl_zoo3.ALGOS.update(ZOO_ALGOS)
    register_samplers()


def _option_value(args: Sequence[str], names: Sequence[str]) -> str | None:
    parser = argparse.ArgumentParser(add_help=False, allow_abbrev=False)
    parser.add_argument(*names, dest="value", default=None)
    known, _ = parser.parse_known_args(list(args))
    return known.value


def _has_option(args: Sequence[str], names: Sequence[str]) -> bool:
    return any(arg == name or arg.startswith(f"{name}=") for arg in args for name in names)


def _config_has_entry(path: Path, env: str) -> bool:
    with open(path) as file:
        entries = yaml.safe_load(file) or {}
    return env in entries or "default" in entries


def _prepare_args(args: list[str]) -> list[str]:
    """The conveniences of :func:`main`: the packaged config for ``train``, ``--no-render`` for ``enjoy``."""
    script, rest = args[0], args[1:]
    algo = _option_value(rest, ["--algo"]) or "ppo"  # rl-zoo3's default algo
    env = _option_value(rest, ["--env"])
    if script == "train" and algo in ZOO_ALGOS and not _has_option(rest, ["-conf", "--conf-file"]):
        path = config_path(algo)
        if algo in _OWN_ALGOS or (env is not None and _config_has_entry(path, env)):
            rest = [*rest, "--conf-file", str(path)]
    if script == "enjoy" and env is not None and env.startswith("sb3_irrl/") and not _has_option(rest, ["--no-render"]):
        rest = [*rest, "--no-render"]
    if script in ("plot_train", "all_plots"):
        # their --env is matched against the log folder names, where rl-zoo3 writes "sb3_irrl-<Name>-v0_<n>"
        rest = [arg.replace("/", "-") if arg in gym.registry and arg.startswith("sb3_irrl/") else arg for arg in rest]
    return [script, *rest]


def main(argv: Sequence[str] | None = None) -> None:
    """
    ``sb3-irrl-zoo SCRIPT [rl-zoo3 options]``: register the algorithms in rl-zoo3 and run its script
    (``train``, ``enjoy``, ``plot_train``, ``plot_from_file``, ``all_plots``) with the given options.

    :param argv: the arguments after the program name (default ``sys.argv[1:]``)
    """
    args = list(sys.argv[1:] if argv is None else argv)
    if not args or args[0] in ("-h", "--help"):
        print(
            f"usage: sb3-irrl-zoo {{{','.join(ZOO_SCRIPTS)}}} [rl-zoo3 options]\n"
            f"algorithms added to rl-zoo3: {', '.join(ZOO_ALGOS)}; environments: {', '.join(ENV_IDS.values())}\n"
            "'sb3-irrl-zoo train -h' lists the options of rl-zoo3's train script."
        )
        return
    if args[0] not in ZOO_SCRIPTS:
        raise SystemExit(f"sb3-irrl-zoo: unknown script {args[0]!r}, use one of {', '.join(ZOO_SCRIPTS)}")
    try:
        import rl_zoo3.cli
    except ImportError as error:
        raise SystemExit(f"sb3-irrl-zoo needs rl-zoo3: pip install 'sb3_irrl[zoo]' ({error})") from error
    import rl_zoo3.train

    from sb3_irrl.hyperparams_opt import TuningExperimentManager

    register_algos()
    saved_argv, saved_manager = sys.argv, rl_zoo3.train.ExperimentManager
    sys.argv = [saved_argv[0] if saved_argv else "sb3-irrl-zoo", *_prepare_args(args)]
    # train's search also draws the residual bound of a residual task (a wrapper argument, out of a sampler's reach)
    rl_zoo3.train.ExperimentManager = TuningExperimentManager  # type: ignore[misc]
    try:
        rl_zoo3.cli.main()
    finally:
        sys.argv = saved_argv
        rl_zoo3.train.ExperimentManager = saved_manager  # type: ignore[misc]


if __name__ == "__main__":
    main()
