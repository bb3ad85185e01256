"""The ``sb3-irrl train / evaluate / benchmark / plot`` sub-commands (parsers and handlers; the options they share
are in :mod:`~sb3_irrl.experiments.options`).

Only the standard library is imported here: torch, SB3 and matplotlib are imported when a command runs, so that
``sb3-irrl --help`` stays fast.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
from typing import Any

from sb3_irrl.envs.task import DEFAULT_HUMAN_POLICY, HUMAN_POLICY_LABELS, add_human_policy_option
from sb3_irrl.experiments.methods import METHODS
from sb3_irrl.experiments.options import (
    BENCHMARK_DEFAULTS,
    QUICK_PRESET,
    add_budget_arguments,
    budget_settings,
    check_input_file,
    check_output_file,
    check_output_folder,
    defaults_text,
    json_dict,
    positive_int,
    seed_list,
    train_preset,
    zoo_entry_episodes,
    zoo_entry_episodes_text,
)

__all__ = [
    "BENCHMARK_DEFAULTS",
    "QUICK_PRESET",
    "add_benchmark_parser",
    "add_evaluate_parser",
    "add_plot_parser",
    "add_train_parser",
]


def _check_run_paths(out: str, config: str | None) -> None:
    check_output_folder(out, "--out")
    if config is not None:
        check_input_file(config, "--config")


def _final_table(record: dict[str, Any], base: dict[str, Any] | None = None) -> str:
    from sb3_irrl.evaluation import format_table
    from sb3_irrl.experiments.report import metrics_from_dict

    scenario = HUMAN_POLICY_LABELS[record["human_policy"]]
    rows = {} if base is None else {base["label"]: {scenario: metrics_from_dict(base["final"])}}
    rows[record["label"]] = {scenario: metrics_from_dict(record["final"])}
    if record.get("best"):
        rows[f"{record['label']}, best on validation (episode {record['best']['episodes']})"] = {
            scenario: metrics_from_dict(record["best"]["final"])
        }
    return format_table(rows, columns=("success", "collision", "timeout", "time", "return"))


# ------------------------------------------------------------------------------------------------------------ train
def run_train(args: argparse.Namespace) -> int:
    """One run (the ``train`` sub-command); ``--seeds``: one run per seed."""
    from sb3_irrl.experiments.runner import RunInterrupted, RunSpec, run_experiment

    out = args.out or BENCHMARK_DEFAULTS["out"]
    _check_run_paths(out, args.config)
    progress_bar = sys.stderr.isatty() if args.progress_bar is None else args.progress_bar
    if args.seeds is not None:
        return _train_seeds(args, out, progress_bar)
    spec = RunSpec(
        method=args.method,
        human_policy=args.human_policy,
        seed=args.seed,
        out=out,
        progress_bar=progress_bar,
        verbose=0 if args.quiet else 1,
        **budget_settings(args, train_preset(args.method, args.human_policy, args.config)),
    )
    try:
        record = run_experiment(spec, force=args.force)
    except RunInterrupted as error:  # IRRL deferred the Ctrl-C to the end of a step and a checkpoint was written
        print(f"interrupted ({error}); run the same command again to resume from the checkpoint", file=sys.stderr)
        return 130
    except KeyboardInterrupt:
        print("interrupted; run the same command again to resume from the last checkpoint", file=sys.stderr)
        return 130
    from dataclasses import replace

    base = None
    if spec.method != "sfm":
        # the before/after view: the SFM base on the same final test cases (skipped when already evaluated)
        base = run_experiment(replace(spec, method="sfm", progress_bar=False), force=False)
    print(_final_table(record, base), end="")
    print(f"wrote {os.path.join(spec.run_dir, 'run.json')}")
    if args.plots:
        from sb3_irrl.experiments.plots import make_figures
        from sb3_irrl.experiments.report import load_runs, runs_of

        mine = [spec] if base is None else [spec, replace(spec, method="sfm")]
        figures = make_figures(runs_of(load_runs(spec.out), mine), os.path.join(spec.run_dir, "figures"))
        for path in figures:
            print(f"wrote {path}")
    return 0


def _train_seeds(args: argparse.Namespace, out: str, progress_bar: bool) -> int:
    """``train --seeds``: one run per seed (IRRL: all of them in one BatchedIRRL), the table over the seeds."""
    import time
    from dataclasses import replace

    from sb3_irrl.experiments.methods import METHODS as methods
    from sb3_irrl.experiments.runner import RunSpec, run_experiment, run_seed_batch

    batched = methods[args.method].algo == "irrl" and args.batch and len(args.seeds) > 1
    specs = [
        RunSpec(
            method=args.method,
            human_policy=args.human_policy,
            seed=seed,
            out=out,
            progress_bar=progress_bar and not batched,
            verbose=0 if args.quiet else 1,
            **budget_settings(args, train_preset(args.method, args.human_policy, args.config)),
        )
        for seed in args.seeds
    ]
    started = time.perf_counter()
    try:
        if batched:
            records = run_seed_batch(specs, force=args.force)
        else:
            records = [run_experiment(spec, force=args.force) for spec in specs]
    except KeyboardInterrupt as error:  # the unfinished runs checkpointed (IRRL) or resume from their last checkpoint
        print(f"interrupted ({error}); run the same command again to resume", file=sys.stderr)
        return 130
    seconds = time.perf_counter() - started
    if args.method != "sfm":
        records.append(run_experiment(replace(specs[0], method="sfm", progress_bar=False), force=False))
    folder = os.path.dirname(specs[0].run_dir)
    paths = _report(folder, records, args.plots, args.plots)
    with open(os.path.join(folder, "table.md"), encoding="utf-8") as file:
        print(file.read(), end="")
    how = "in one batched process" if batched else "one after the other"
    print(f"{len(args.seeds)} seeds {how}: {seconds:.0f} s")
    print("wrote " + ", ".join([*(os.path.join(spec.run_dir, "run.json") for spec in specs), *paths]))
    return 0


def add_train_parser(subparsers: Any) -> None:
    """Add ``sb3-irrl train``."""
    parser = subparsers.add_parser(
        "train",
        help="train one method on one pedestrian model with one seed (curves, final 500-case evaluation, checkpoints)",
        description=(
            "Train one method for a number of training episodes, evaluate the deterministic policy on the first test "
            "cases every K episodes, then on the final test cases. Writes <out>/runs/<human_policy>/<method>/seed<k>/ "
            "(run.json, model.zip); a killed run resumes from its last checkpoint when started again."
        ),
    )
    parser.add_argument("--method", choices=list(METHODS), default="irrl")
    add_human_policy_option(parser)
    seeds = parser.add_mutually_exclusive_group()
    seeds.add_argument("--seed", type=int, default=0)
    seeds.add_argument(
        "--seeds",
        type=seed_list,
        default=None,
        help=(
            "several runs, e.g. 0-15 or 0,3,7: each writes the files of its own run; IRRL learns them all in one "
            "process, stepped in lockstep (see --no-batch); then the table over the seeds in "
            "<out>/runs/<human_policy>/<method>/"
        ),
    )
    parser.add_argument(
        "--batch",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="with --seeds and IRRL: learn the seeds in one BatchedIRRL (default) or one after the other",
    )
    parser.add_argument("--out", default=None, help=f"output root (default {BENCHMARK_DEFAULTS['out']})")
    add_budget_arguments(parser, f"{defaults_text(BENCHMARK_DEFAULTS)} ({zoo_entry_episodes_text()})")
    parser.add_argument(
        "--progress-bar",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="tqdm bar (default: when stderr is a terminal)",
    )
    parser.add_argument("--quiet", action="store_true", help="no line per evaluation")
    parser.add_argument(
        "--plots",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="learning curves and IRRL-vs-base trajectories in <run>/figures (default on)",
    )
    parser.add_argument(
        "--force", action="store_true", help="delete this run's earlier files (finished or not) and start afresh"
    )
    parser.set_defaults(func=run_train)


# --------------------------------------------------------------------------------------------------------- evaluate
def run_evaluate(args: argparse.Namespace) -> int:
    """The paper's metrics of a model or of the base controller (the ``evaluate`` sub-command)."""
    from sb3_irrl.evaluation import PAPER_COLUMNS, format_table
    from sb3_irrl.experiments.methods import build_envs, check_method, load_model
    from sb3_irrl.experiments.runner import read_json, write_json

    if args.config is not None:
        check_input_file(args.config, "--config")
    if args.json is not None:
        check_output_file(args.json, "--json")
    record: dict[str, Any] | None = None
    if args.model is not None:
        if not os.path.isfile(args.model):
            raise ValueError(f"model file {args.model!r} does not exist")
        run_json = os.path.join(os.path.dirname(os.path.abspath(args.model)), "run.json")
        if os.path.isfile(run_json):
            record = read_json(run_json)
    method_name = args.method or (record["method"] if record else None)
    if method_name is None:
        raise ValueError("--method is needed: there is no run.json next to the model to tell which method trained it")
    method = check_method(method_name)
    if method.algo is None:
        if args.model is not None:
            raise ValueError(f"method {method.name!r} is the base controller: it takes no model file")
        from sb3_irrl.controllers import SocialForcePolicy

        policy: Any = SocialForcePolicy()
    else:
        if args.model is None:
            raise ValueError(f"method {method.name!r} needs a MODEL.zip")
        policy = load_model(method, args.model)
    budget = record["config"]["budget"] if record else {}
    crowds = args.human_policy or ([record["human_policy"]] if record else [DEFAULT_HUMAN_POLICY])
    rows: dict[str, dict[str, Any]] = {method.label: {}}
    dump = []
    for crowd in crowds:
        env = build_envs(
            method,
            crowd,
            config=args.config or budget.get("config"),
            wrapper_overrides=(args.wrapper_kwargs or budget.get("wrapper_kwargs") or {}) if method.residual else None,
        )
        from sb3_irrl.evaluation import evaluate_navigation

        metrics = evaluate_navigation(policy, env, n_episodes=args.episodes, first_case=args.first_case, phase=args.phase)
        rows[method.label][HUMAN_POLICY_LABELS[crowd]] = metrics
        dump.append(
            {"method": method.name, "model": args.model, "human_policy": crowd, "phase": args.phase, **metrics.as_dict()}
        )
    print(format_table(rows, fmt=args.format, columns=args.columns or PAPER_COLUMNS), end="")
    if args.json:
        write_json(args.json, dump)
    return 0


def add_evaluate_parser(subparsers: Any) -> None:
    """Add ``sb3-irrl evaluate``."""
    from sb3_irrl.evaluation import TABLE_COLUMNS

    parser = subparsers.add_parser(
        "evaluate",
        help="the paper's metrics of a trained model (or of the SFM base) on the CrowdNav test cases",
        description=(
            "Evaluate MODEL.zip (the method and its settings are read from the run.json next to it, or give --method) "
            "or the base controller (--method sfm, no model) on the CrowdNav test cases."
        ),
    )
    parser.add_argument("model", nargs="?", default=None, help="a model.zip written by train/benchmark")
    parser.add_argument("--method", choices=list(METHODS), default=None, help="the method (default: from run.json)")
    add_human_policy_option(parser, many=True, default=None)
    parser.add_argument("--episodes", type=positive_int, default=500, help="number of cases (default 500)")
    parser.add_argument("--first-case", type=int, default=0)
    parser.add_argument("--phase", choices=["test", "val"], default="test", help="CrowdNav case set (default test)")
    parser.add_argument("--config", default=None, help="zoo YAML file (default: the run's)")
    parser.add_argument("--wrapper-kwargs", type=json_dict, default=None, help="JSON residual-wrapper arguments")
    parser.add_argument("--format", choices=["markdown", "csv"], default="markdown")
    parser.add_argument("--columns", nargs="+", choices=list(TABLE_COLUMNS), default=None)
    parser.add_argument("--json", default=None, help="also write the metrics to this JSON file")
    parser.set_defaults(func=run_evaluate)


# -------------------------------------------------------------------------------------------------------- benchmark
def _report(out: str, records: list[dict[str, Any]], plots: bool, trajectories: bool) -> list[str]:
    from sb3_irrl.experiments.report import write_tables

    paths = list(write_tables(records, out).values())
    if plots:
        from sb3_irrl.experiments.plots import make_figures

        paths += make_figures(records, os.path.join(out, "figures"), trajectories=trajectories)
    return paths


def run_benchmark(args: argparse.Namespace) -> int:
    """The Table I grid (the ``benchmark`` sub-command)."""
    from sb3_irrl.experiments.grid import grid_specs, run_grid
    from sb3_irrl.experiments.report import load_runs, runs_of

    preset = QUICK_PRESET if args.quick else BENCHMARK_DEFAULTS
    out = args.out or preset["out"]
    _check_run_paths(out, args.config)
    specs = grid_specs(
        args.methods,
        args.human_policy,
        args.seeds if args.seeds is not None else preset["seeds"],
        out=out,
        verbose=1,
        **budget_settings(args, preset),
    )
    if not args.quick and not args.episodes:
        # IRRL's packaged entries were measured at their own budget (its actor's rate decays over it), as in ``train``
        specs = [
            dataclasses.replace(s, episodes=zoo_entry_episodes(s.method, s.human_policy, args.config, s.episodes))
            for s in specs
        ]
    try:
        result = run_grid(
            specs,
            jobs=args.jobs,
            backend=args.backend,
            ray_address=args.ray_address,
            progress_bar=not args.no_progress_bar,
            force=args.force,
            batch_seeds=args.batch_seeds,
        )
    except KeyboardInterrupt:
        print("interrupted; run the same command again: finished runs are kept, the others resume", file=sys.stderr)
        return 130
    records = runs_of(load_runs(out), specs)
    print(
        f"{len(result.finished)} runs finished, {len(result.skipped)} skipped (done before), {len(result.failed)} failed "
        f"in {result.seconds:.0f} s",
        file=sys.stderr,
    )
    if records:
        paths = _report(out, records, not args.no_plots, not args.no_trajectories)
        with open(os.path.join(out, "table.md"), encoding="utf-8") as file:
            print(file.read(), end="")
        print("wrote " + ", ".join(paths))
    for run_dir, error in result.failed.items():
        print(f"FAILED {run_dir}: {error.strip().splitlines()[-1] if error.strip() else error}", file=sys.stderr)
    return 0 if result.ok else 1


def add_benchmark_parser(subparsers: Any) -> None:
    """Add ``sb3-irrl benchmark``."""
    parser = subparsers.add_parser(
        "benchmark",
        help="the paper's Table I grid (methods x pedestrian models x seeds) in parallel, tables and figures",
        description=(
            "Run every method on every pedestrian model with every seed in parallel worker processes (or Ray tasks), "
            "then write table.md/csv/json (mean ± std over seeds, the paper's columns) and figures/. Finished runs are "
            "skipped, interrupted ones resume from their last checkpoint."
        ),
    )
    parser.add_argument("--methods", nargs="+", choices=list(METHODS), default=list(METHODS))
    add_human_policy_option(parser, many=True, default=list(HUMAN_POLICY_LABELS))
    parser.add_argument("--seeds", nargs="+", type=int, default=None, help=f"default {BENCHMARK_DEFAULTS['seeds']}")
    parser.add_argument(
        "--quick",
        action="store_true",
        help=(
            f"tiny budgets ({QUICK_PRESET['episodes']} episodes, curves every {QUICK_PRESET['eval_every']} on "
            f"{QUICK_PRESET['eval_episodes']} cases, {QUICK_PRESET['final_episodes']} final cases, "
            f"seeds {QUICK_PRESET['seeds']}, out {QUICK_PRESET['out']}): every table and figure in minutes; "
            "explicit options win"
        ),
    )
    parser.add_argument("--out", default=None, help=f"output folder (default {BENCHMARK_DEFAULTS['out']})")
    parser.add_argument(
        "--jobs", type=positive_int, default=max(1, len(os.sched_getaffinity(0))), help="parallel runs (default: CPUs)"
    )
    parser.add_argument("--backend", choices=["process", "ray"], default="process")
    parser.add_argument(
        "--batch-seeds",
        action="store_true",
        help="train the seeds of each IRRL method and pedestrian model in one worker as one BatchedIRRL "
        "(every run still writes its own files)",
    )
    parser.add_argument("--ray-address", default=None, help="an existing Ray cluster (default: start a local instance)")
    add_budget_arguments(
        parser, f"{defaults_text(BENCHMARK_DEFAULTS)}, seeds {BENCHMARK_DEFAULTS['seeds']} ({zoo_entry_episodes_text()})"
    )
    parser.add_argument("--no-plots", action="store_true", help="tables only")
    parser.add_argument("--no-trajectories", action="store_true", help="no trajectory figures")
    parser.add_argument("--no-progress-bar", action="store_true")
    parser.add_argument("--force", action="store_true", help="delete the grid's earlier runs (finished or not) and rerun them")
    parser.set_defaults(func=run_benchmark)


# ------------------------------------------------------------------------------------------------------------- plot
def run_plot(args: argparse.Namespace) -> int:
    """Figures (and tables) of every finished run in a folder (the ``plot`` sub-command)."""
    from sb3_irrl.experiments.plots import make_figures
    from sb3_irrl.experiments.report import load_runs, write_tables

    figures = args.out or os.path.join(args.folder, "figures")
    check_output_folder(figures, "--out" if args.out else "FOLDER")
    if args.tables:
        check_output_folder(args.folder, "FOLDER")
    records = load_runs(args.folder)
    if not records:
        raise ValueError(f"no finished runs (runs/<human_policy>/<method>/seed<k>/run.json) under {args.folder!r}")
    paths = make_figures(records, figures, trajectories=not args.no_trajectories)
    if args.tables:
        paths += list(write_tables(records, args.folder).values())
    print("wrote " + ", ".join(paths))
    return 0


def add_plot_parser(subparsers: Any) -> None:
    """Add ``sb3-irrl plot``."""
    parser = subparsers.add_parser(
        "plot",
        help="learning curves, the incremental-methods figure, the residual ablation, trajectories (PNG)",
        description="Draw the figures of every finished run under FOLDER (written by train or benchmark).",
    )
    parser.add_argument("folder", help="a train/benchmark output folder")
    parser.add_argument("--out", default=None, help="figure folder (default FOLDER/figures)")
    parser.add_argument("--no-trajectories", action="store_true", help="skip the trajectory comparisons")
    parser.add_argument("--tables", action="store_true", help="also (re)write table.md/csv/json of all runs in FOLDER")
    parser.set_defaults(func=run_plot)
