"""The ``sb3-irrl`` command line.

Sub-commands are registered in :data:`SUBCOMMANDS` (name -> function adding its parser); each parser sets
``func`` to the function that runs it. Available now:

* ``baselines``: evaluate the hand-made controllers (SFM, ORCA, linear) on the CrowdNav test cases with SFM
  and ORCA pedestrians and print the paper's Table I rows (Markdown or CSV).
* ``online``: the robot bridge (learning on a robot, see ``docs/robot.md``).
* ``train``, ``evaluate``, ``benchmark``, ``plot``: the experiments of the paper (Table I and the figures), see
  :mod:`sb3_irrl.experiments` and ``docs/experiments.md``.

Example::

    sb3-irrl baselines --episodes 500
    sb3-irrl baselines --controllers sfm --human-policy orca --columns success collision timeout time return --format csv
    sb3-irrl train --method irrl --human-policy sfm --seed 0 --episodes 200 --eval-every 50
    sb3-irrl benchmark --quick
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Callable, Sequence
from typing import Any

from sb3_irrl.envs.task import HUMAN_POLICIES, HUMAN_POLICY_LABELS, add_human_policy_option
from sb3_irrl.evaluation import PAPER_COLUMNS, TABLE_COLUMNS, NavigationMetrics, evaluate_navigation, format_table

#: Controller key -> (table label, "module:Class").
CONTROLLERS: dict[str, tuple[str, str]] = {
    "sfm": ("SFM (base policy)", "sb3_irrl.controllers.social_force:SocialForcePolicy"),
    "orca": ("ORCA", "sb3_irrl.controllers.orca:ORCAPolicy"),
    "linear": ("Linear", "sb3_irrl.controllers.linear:LinearPolicy"),
}


def _make_controller(key: str, time_step: float, v_pref: float) -> Any:
    from sb3_irrl.wrappers.residual import make_base_policy

    return make_base_policy(CONTROLLERS[key][1], env_defaults={"time_step": time_step}, v_pref=v_pref)


def run_baselines(args: argparse.Namespace) -> int:
    """Evaluate the base controllers and print the table (the ``baselines`` sub-command)."""
    from sb3_irrl.envs import CrowdNavEnv
    from sb3_irrl.experiments.options import check_output_file

    for path, option in ((args.output, "--output"), (args.json, "--json")):
        if path:
            check_output_file(path, option)
    rows: dict[str, dict[str, NavigationMetrics]] = {}
    dump: list[dict[str, Any]] = []
    for controller in args.controllers:
        label = CONTROLLERS[controller][0]
        rows[label] = {}
        for crowd in args.human_policy:
            env = CrowdNavEnv(human_policy=crowd, robot_visible=not args.robot_invisible, time_step=args.time_step)
            policy = _make_controller(controller, args.time_step, env.robot_v_pref)
            start = time.perf_counter()
            metrics = evaluate_navigation(policy, env, n_episodes=args.episodes, first_case=args.first_case)
            elapsed = time.perf_counter() - start
            rows[label][HUMAN_POLICY_LABELS[crowd]] = metrics
            if not args.quiet:
                summary = ", ".join(f"{k} {v:.3f}" for k, v in metrics.as_dict().items() if k != "n_episodes")
                print(
                    f"[{controller} robot / {crowd} pedestrians, {args.episodes} cases, {elapsed:.1f} s] {summary}",
                    file=sys.stderr,
                )
            dump.append({"controller": controller, "human_policy": crowd, "seconds": elapsed, **metrics.as_dict()})
    scenarios = [HUMAN_POLICY_LABELS[c] for c in args.human_policy]
    table = format_table(rows, fmt=args.format, columns=args.columns, scenarios=scenarios)
    print(table, end="")
    if args.output:
        with open(args.output, "w", encoding="utf-8") as file:
            file.write(table)
    if args.json:
        with open(args.json, "w", encoding="utf-8") as file:
            json.dump(dump, file, indent=1)
    return 0


def _add_baselines_parser(subparsers: Any) -> None:
    parser = subparsers.add_parser(
        "baselines",
        help="evaluate the hand-made controllers on the CrowdNav test cases (Table I rows)",
        description="Evaluate SFM / ORCA / linear robot controllers on the CrowdNav test cases with SFM and ORCA pedestrians.",
    )
    parser.add_argument("--controllers", nargs="+", choices=list(CONTROLLERS), default=list(CONTROLLERS))
    add_human_policy_option(parser, many=True, default=list(HUMAN_POLICIES))
    parser.add_argument("--episodes", type=int, default=500, help="number of test cases (default 500)")
    parser.add_argument("--first-case", type=int, default=0, help="first test case index")
    parser.add_argument("--time-step", type=float, default=0.25, help="control period [s]")
    parser.add_argument(
        "--robot-invisible", action="store_true", help="uncooperative pedestrians (default: robot visible, as in the paper)"
    )
    parser.add_argument("--format", choices=["markdown", "csv"], default="markdown")
    parser.add_argument(
        "--columns", nargs="+", choices=list(TABLE_COLUMNS), default=list(PAPER_COLUMNS), help="Markdown columns per crowd"
    )
    parser.add_argument("--output", help="also write the table to this file")
    parser.add_argument("--json", help="write every run's metrics to this JSON file")
    parser.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    parser.set_defaults(func=run_baselines)


def _add_online_parser(subparsers: Any) -> None:
    # Imported here: the robot bridge pulls in its configuration code only when asked for.
    from sb3_irrl.experiments.online import add_parser

    add_parser(subparsers)


def _add_experiment_parser(name: str) -> Callable[[Any], None]:
    def add(subparsers: Any) -> None:
        # Only the standard library and numpy at parser time: torch, SB3 and matplotlib load when a command runs.
        from sb3_irrl.experiments import commands

        getattr(commands, f"add_{name}_parser")(subparsers)

    return add


#: Sub-command name -> function that adds its parser.
SUBCOMMANDS: dict[str, Callable[[Any], None]] = {
    "baselines": _add_baselines_parser,
    "online": _add_online_parser,
    "train": _add_experiment_parser("train"),
    "evaluate": _add_experiment_parser("evaluate"),
    "benchmark": _add_experiment_parser("benchmark"),
    "plot": _add_experiment_parser("plot"),
}


def build_parser() -> argparse.ArgumentParser:
    """The ``sb3-irrl`` argument parser with every registered sub-command."""
    parser = argparse.ArgumentParser(
        prog="sb3-irrl", description="Incremental Residual RL for social navigation (SB3 plugin)."
    )
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    subparsers.required = True
    for add_parser in SUBCOMMANDS.values():
        add_parser(subparsers)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``sb3-irrl`` console script.

    :param argv: arguments (default: ``sys.argv[1:]``)
    :return: exit status
    """
    parser = build_parser()
    args = parser.parse_args(argv)
    episodes = getattr(args, "episodes", None)
    if episodes is not None and episodes <= 0:
        parser.error("--episodes must be positive")
    first_case = getattr(args, "first_case", None)
    if first_case is not None:  # cases beyond a phase's capacity would replay another phase's cases
        from sb3_irrl.envs.task import CASE_CAPACITY

        phase = getattr(args, "phase", None) or "test"
        last = CASE_CAPACITY[phase] - (episodes or 1)
        if not 0 <= first_case <= last:
            count = f" for {episodes} episodes" if episodes else ""
            parser.exit(
                2,
                f"sb3-irrl {args.command}: error: --first-case must be in [0, {last}]{count} (the {phase} cases are "
                f"0 to {CASE_CAPACITY[phase] - 1}), got {first_case}\n",
            )
    try:
        return int(args.func(args))
    except ValueError as error:  # bad input found once the command runs: a message, not a traceback
        parser.exit(2, f"sb3-irrl {args.command}: error: {error}\n")


if __name__ == "__main__":
    sys.exit(main())
