"""The command-line options the ``sb3-irrl`` sub-commands share: the budget presets, the argument types, the budget
and hyperparameter options, and the checks of path arguments (made before any work, so that a bad path is a one-line
error, not a traceback hours into a run).

Only the standard library is imported here (``sb3-irrl --help`` stays fast).
"""

from __future__ import annotations

import argparse
import json
import os
from typing import Any

__all__ = [
    "BENCHMARK_DEFAULTS",
    "QUICK_PRESET",
    "TRAIN_EPISODES",
    "add_budget_arguments",
    "budget_settings",
    "check_input_file",
    "check_output_file",
    "check_output_folder",
    "defaults_text",
    "json_dict",
    "positive_int",
    "seed_list",
    "train_preset",
    "zoo_entry_episodes",
    "zoo_entry_episodes_text",
]

#: Budgets of ``sb3-irrl benchmark`` and ``train`` when not given (``train``: see :data:`TRAIN_EPISODES`).
BENCHMARK_DEFAULTS: dict[str, Any] = {
    "seeds": [0, 1, 2],
    "episodes": 1000,
    "eval_every": 100,
    "eval_episodes": 100,
    "final_episodes": 500,
    "out": os.path.join("results", "benchmark"),
}
#: ``sb3-irrl train``'s episode budget where the packaged zoo entry was measured at another one than
#: :data:`BENCHMARK_DEFAULTS`: IRRL's entries in ``zoo_configs/irrl.yml`` (``n_timesteps`` 3e4 with either pedestrian
#: model, about 600 episodes), keyed by (method, pedestrian model). The actor's rate decays over the budget in
#: episodes, so the budget is part of the setting (docs/results.md, "Exploration as long as an episode, centered").
TRAIN_EPISODES: dict[tuple[str, str], int] = {("irrl", "sfm"): 600, ("irrl", "orca"): 600}
#: ``--quick``: tiny budgets that still produce every table and figure (a few minutes on 2 cores).
QUICK_PRESET: dict[str, Any] = {
    "seeds": [0, 1],
    "episodes": 6,
    "eval_every": 2,
    "eval_episodes": 5,
    "final_episodes": 10,
    "out": os.path.join("results", "benchmark_quick"),
}


def json_dict(text: str) -> dict[str, Any]:
    """An ``argparse`` type: a JSON object (``'{"learning_rate": 0.001}'``) as a dict."""
    try:
        value = json.loads(text)
    except json.JSONDecodeError as error:
        raise argparse.ArgumentTypeError(f"not valid JSON ({error}): {text!r}") from error
    if not isinstance(value, dict):
        raise argparse.ArgumentTypeError(f"expected a JSON object such as '{{\"learning_rate\": 0.001}}', got {text!r}")
    return value


def positive_int(text: str) -> int:
    """An ``argparse`` type: an integer ``>= 1``."""
    try:
        value = int(text)
    except ValueError as error:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from error
    if value <= 0:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {value}")
    return value


def seed_list(text: str) -> list[int]:
    """An ``argparse`` type: distinct non-negative seeds as ranges and values, ``"0-15"``, ``"0,3,7"``, ``"0-3,8"``."""
    seeds: list[int] = []
    for part in text.split(","):
        bounds = part.strip().split("-")
        if len(bounds) > 2 or not all(bound.strip().isdigit() for bound in bounds):
            raise argparse.ArgumentTypeError(f"expected non-negative seeds such as '0-15', '0,3,7' or '0-3,8', got {text!r}")
        low, high = int(bounds[0]), int(bounds[-1])
        if high < low:
            raise argparse.ArgumentTypeError(f"the range {part.strip()!r} in {text!r} ends before it starts")
        seeds.extend(range(low, high + 1))
    if len(set(seeds)) != len(seeds):
        raise argparse.ArgumentTypeError(f"the seeds must be distinct, got {text!r}")
    return seeds


def add_budget_arguments(parser: argparse.ArgumentParser, description: str) -> None:
    """Add the budget options (episodes, evaluations, checkpoints), the hyperparameter options and ``--tensorboard``.

    :param parser: the sub-command's parser
    :param description: the budget group's help line (its defaults)
    """
    group = parser.add_argument_group("budget", description)
    group.add_argument("--episodes", type=positive_int, default=None, help="training episodes per run")
    group.add_argument("--eval-every", type=positive_int, default=None, help="evaluate every K training episodes")
    group.add_argument("--eval-episodes", type=positive_int, default=None, help="test cases per curve point")
    group.add_argument("--final-episodes", type=positive_int, default=None, help="test cases of the final evaluation")
    group.add_argument(
        "--select-best", action="store_true", help="also evaluate on validation cases and keep the best model (reported too)"
    )
    group.add_argument(
        "--val-episodes", type=positive_int, default=None, help="validation cases per point (default: --eval-episodes)"
    )
    group.add_argument("--checkpoint-every", type=positive_int, default=1, help="checkpoint every N evaluations (default 1)")
    hyper = parser.add_argument_group("hyperparameters (default: the packaged rl-zoo3 files, zoo_configs/<algo>.yml)")
    hyper.add_argument("--config", default=None, help="a zoo YAML file to read instead of the packaged one")
    hyper.add_argument("--hyperparams", type=json_dict, default={}, help="JSON constructor arguments replacing the config's")
    hyper.add_argument(
        "--wrapper-kwargs", type=json_dict, default={}, help="JSON residual-wrapper arguments, e.g. residual_scale"
    )
    parser.add_argument("--tensorboard", action="store_true", help="TensorBoard logs in <run dir>/tb")


def budget_settings(args: argparse.Namespace, preset: dict[str, Any]) -> dict[str, Any]:
    """The :class:`~sb3_irrl.experiments.spec.RunSpec` fields of the budget options, ``preset`` filling those not given."""
    return {
        "episodes": args.episodes or preset["episodes"],
        "eval_every": args.eval_every or preset["eval_every"],
        "eval_episodes": args.eval_episodes or preset["eval_episodes"],
        "final_episodes": args.final_episodes or preset["final_episodes"],
        "select_best": args.select_best,
        "val_episodes": args.val_episodes,
        "checkpoint_every": args.checkpoint_every,
        "config": args.config,
        "hyperparams": dict(args.hyperparams),
        "wrapper_kwargs": dict(args.wrapper_kwargs),
        "tensorboard": args.tensorboard,
    }


def train_preset(method: str, human_policy: str, config: str | None) -> dict[str, Any]:
    """
    The budgets of ``sb3-irrl train``: :data:`BENCHMARK_DEFAULTS` with the episodes of :data:`TRAIN_EPISODES` for
    the packaged zoo entries (not with ``--config``, another file's entries).

    :param method: the method's name
    :param human_policy: the pedestrian model
    :param config: the ``--config`` file, or None for the packaged zoo files
    """
    preset = dict(BENCHMARK_DEFAULTS)
    preset["episodes"] = zoo_entry_episodes(method, human_policy, config, preset["episodes"])
    return preset


def zoo_entry_episodes(method: str, human_policy: str, config: str | None, default: int) -> int:
    """
    The episode budget of one run when none is given: :data:`TRAIN_EPISODES` for the packaged zoo entries measured
    at their own budget, ``default`` otherwise (and always with ``--config``, another file's entries).

    :param method: the method's name
    :param human_policy: the pedestrian model
    :param config: the ``--config`` file, or None for the packaged zoo files
    :param default: the command's budget
    """
    if config is None:
        return TRAIN_EPISODES.get((method, human_policy), default)
    return default


def zoo_entry_episodes_text() -> str:
    """The help text naming the budgets of :data:`TRAIN_EPISODES`."""
    per_entry = ", ".join(f"{method} with {model.upper()} pedestrians {n}" for (method, model), n in TRAIN_EPISODES.items())
    return f"{per_entry} episodes: the budgets of the packaged zoo entries"


def defaults_text(preset: dict[str, Any]) -> str:
    """The help line that states a preset's budget."""
    return (
        f"defaults: {preset['episodes']} episodes, evaluation every {preset['eval_every']} on {preset['eval_episodes']} "
        f"test cases, final evaluation on {preset['final_episodes']}"
    )


def _nearest_existing(path: str) -> str:
    existing = os.path.abspath(path)
    while not os.path.lexists(existing):
        existing = os.path.dirname(existing)
    return existing


def check_output_folder(path: str, option: str) -> None:
    """Refuse an output folder that cannot be created or written in.

    :param path: the folder; it need not exist (the command creates it and the folders above it)
    :param option: the option that gave it, named in the message (``"--out"``)
    :raises ValueError: ``path`` is a file or lies under one, or the nearest existing folder on its way cannot be
        written in
    """
    existing = _nearest_existing(path)
    if not os.path.isdir(existing):
        where = "is a file" if existing == os.path.abspath(path) else f"lies under the file {existing!r}"
        raise ValueError(f"{option} {path!r} {where}: expected a folder")
    if not os.access(existing, os.W_OK | os.X_OK):
        raise ValueError(
            f"{option} {path!r}: the folder {existing!r} cannot be written in (no write permission or a read-only file system)"
        )


def check_output_file(path: str, option: str) -> None:
    """Refuse an output file that cannot be written.

    :param path: the file; its folder must exist and be writable (the file is written next to it and renamed)
    :param option: the option that gave it, named in the message (``"--json"``)
    :raises ValueError: ``path`` is a folder, its folder does not exist, or either cannot be written
    """
    if os.path.isdir(path):
        raise ValueError(f"{option} {path!r} is a folder: expected a file name")
    folder = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(folder):
        existing = _nearest_existing(folder)
        problem = "does not exist" if os.path.isdir(existing) else f"lies under the file {existing!r}"
        raise ValueError(f"{option} {path!r}: its folder {folder!r} {problem}")
    if not os.access(folder, os.W_OK | os.X_OK) or (os.path.exists(path) and not os.access(path, os.W_OK)):
        raise ValueError(f"{option} {path!r} cannot be written (no write permission or a read-only file system)")


def check_input_file(path: str, option: str) -> None:
    """Refuse an input file that does not exist or cannot be read.

    :param path: the file
    :param option: the option that gave it, named in the message (``"--config"``)
    :raises ValueError: ``path`` does not exist, is not a file or cannot be read
    """
    if not os.path.exists(path):
        raise ValueError(f"{option} {path!r} does not exist")
    if not os.path.isfile(path):
        raise ValueError(f"{option} {path!r} is not a file")
    if not os.access(path, os.R_OK):
        raise ValueError(f"{option} {path!r} cannot be read")
