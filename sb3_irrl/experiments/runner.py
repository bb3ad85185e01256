"""One run of the benchmark: a method, a pedestrian model, a seed.

:func:`run_experiment` trains for a number of **training episodes**, evaluates the deterministic policy on the first
``eval_episodes`` CrowdNav test cases every ``eval_every`` training episodes (and before the first one: the learning
curve), optionally on as many validation cases to keep the best model (``select_best``), and ends with an evaluation
on the first ``final_episodes`` test cases (the paper: 500) of the final model (and of the best one). Training
episodes come from the environment's own seeded generator, never from the test or validation cases.

Files, in ``<out>/runs/<human_policy>/<method>/seed<k>/``:

* ``run.json``: the result (config, curve, final metrics, timing), written last and atomically: a run with a
  ``run.json`` is finished;
* ``model.zip`` (and ``best_model.zip`` with ``select_best``); ``*_vecnormalize.pkl`` next to them when the zoo
  config normalises observations;
* ``checkpoint.json`` + ``ckpt-<n>/`` while the run is unfinished: the model with its learner state, the filled part
  of a replay buffer, the curve and the counters, written every ``checkpoint_every`` evaluations and when the
  budget is reached, once the learner has learned from the step that ended the evaluation's episode. A run started
  again resumes from there: ``random_state.pkl`` restores every random generator (Python, NumPy, torch, the action
  space's, the environment's) and replays the environment's latest reset, so the resumed run continues bit for bit
  as the uninterrupted one (except PPO, whose rollout of the moment is not saved);
* ``progress.json`` (episodes done, for progress bars), ``tb/`` (TensorBoard, with ``tensorboard``).

The training itself (curve points, checkpoints, resume) is :class:`~sb3_irrl.experiments.trainer.Trainer`'s.
"""

from __future__ import annotations

import os
import sys
import time
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any

from sb3_irrl.experiments.methods import build_envs, hyperparams
from sb3_irrl.experiments.run_files import (
    clear_run,
    episodes_compact,
    jsonable,
    metrics_dict,
    read_json,
    remove_checkpoints,
    run_status,
    save_model,
    save_normalize,
    write_json,
)
from sb3_irrl.experiments.spec import RUN_FORMAT, RunInterrupted, RunSpec
from sb3_irrl.experiments.trainer import Trainer

if TYPE_CHECKING:
    from sb3_irrl.experiments.hyperparams import ZooHyperparams

__all__ = [
    "RUN_FORMAT",
    "RunInterrupted",
    "RunSpec",
    "check_seed_batch",
    "clear_run",
    "read_json",
    "run_experiment",
    "run_seed_batch",
    "run_status",
    "write_json",
]


def _versions() -> dict[str, str]:
    import platform

    import stable_baselines3
    import torch

    import sb3_irrl

    return {
        "sb3_irrl": sb3_irrl.__version__,
        "stable_baselines3": stable_baselines3.__version__,
        "torch": torch.__version__,
        "python": platform.python_version(),
    }


def _config_record(spec: RunSpec, hp: ZooHyperparams | None) -> dict[str, Any]:
    method = spec.method_info
    record: dict[str, Any] = {"budget": spec.budget(), "label": method.label, "algo": method.algo, "residual": method.residual}
    if hp is not None:
        record.update(
            {
                "zoo_config": str(hp.config),
                "env_id": hp.env_id,
                "env_kwargs": hp.env_kwargs,
                "wrapper_kwargs": {**hp.wrapper_kwargs, **spec.wrapper_kwargs} if method.residual else None,
                "policy": hp.policy if method.residual else "MultiInputPolicy",
                "algo_kwargs": {**hp.algo_kwargs, **spec.hyperparams},
                "normalize": hp.normalize,
            }
        )
    else:
        record.update(
            {"env_kwargs": {"human_policy": spec.human_policy, "robot_visible": True}, "policy": "SocialForcePolicy"}
        )
    record["versions"] = _versions()
    return record


def _run_base(spec: RunSpec, log: Callable[[str], None]) -> dict[str, Any]:
    """The base controller: no training, its evaluation on the same cases as the learners'."""
    from sb3_irrl.controllers import SocialForcePolicy
    from sb3_irrl.evaluation import evaluate_navigation

    start = time.perf_counter()
    env = build_envs(spec.method_info, spec.human_policy)
    policy = SocialForcePolicy()
    reference = evaluate_navigation(policy, env, n_episodes=spec.eval_episodes)
    final = evaluate_navigation(policy, env, n_episodes=spec.final_episodes)
    record: dict[str, Any] = {
        "curve_reference": metrics_dict(reference),
        "final": metrics_dict(final),
        "final_episodes": episodes_compact(final),
    }
    if spec.select_best:
        val = evaluate_navigation(policy, env, n_episodes=spec.val_episodes or spec.eval_episodes, phase="val")
        record["val_reference"] = metrics_dict(val)
    elapsed = time.perf_counter() - start
    record["timing"] = {"final_eval_s": elapsed, "total_s": elapsed}
    log(
        f"[sfm/{spec.human_policy}] {spec.final_episodes} test cases: success {record['final']['success_rate']:.3f} "
        f"return {record['final']['return']:.3f} ({elapsed:.1f} s)"
    )
    return record


def _prepare(
    spec: RunSpec, log: Callable[[str], None], force: bool
) -> tuple[dict[str, Any] | None, dict[str, Any], ZooHyperparams | None]:
    """
    Check the run folder and make the record's header.

    :return: the finished record when there is nothing to do (or None), the header of ``run.json`` and the
        method's hyperparameters (None for the base controller)
    :raises ValueError: the run folder holds a run made with other settings (and not ``force``)
    """
    if force:
        clear_run(spec)
    status = run_status(spec)
    if status == "conflict":
        raise ValueError(
            f"{spec.run_dir} holds a run made with other settings; remove it, choose another output folder or use --force"
        )
    if status == "done":
        log(f"[{spec.method}/{spec.human_policy}/seed{spec.seed}] finished already: {spec.run_dir}/run.json")
        return dict(read_json(os.path.join(spec.run_dir, "run.json"))), {}, None
    os.makedirs(spec.run_dir, exist_ok=True)
    hp = hyperparams(spec.method_info, spec.human_policy, spec.config) if spec.method_info.learns else None  # read once
    header = {
        "format": RUN_FORMAT,
        "method": spec.method,
        "label": spec.method_info.label,
        "human_policy": spec.human_policy,
        "seed": spec.seed,
        "config": _config_record(spec, hp),
    }
    if spec.method_info.algo is None:
        record = {**header, **_run_base(spec, log)}
        write_json(os.path.join(spec.run_dir, "run.json"), record)
        return dict(jsonable(record)), header, hp
    return None, header, hp


def _finish(trainer: Trainer, header: dict[str, Any], wall: float, log: Callable[[str], None]) -> dict[str, Any]:
    """The final evaluation of a trained run; writes ``model.zip`` and ``run.json``, removes the checkpoints."""
    from sb3_irrl.evaluation import evaluate_navigation

    spec = trainer.spec
    trainer.write_progress("final evaluation")
    start = time.perf_counter()
    final = evaluate_navigation(trainer.eval_policy(), trainer.eval_env, n_episodes=spec.final_episodes)
    model_path = os.path.join(spec.run_dir, "model.zip")
    save_model(trainer.model, model_path)
    save_normalize(trainer.vec_normalize, model_path)
    record = {
        **header,
        "episodes": trainer.episodes,
        "steps": int(trainer.model.num_timesteps),
        "curve": trainer.curve,
        "final": metrics_dict(final),
        "final_episodes": episodes_compact(final),
        "model": "model.zip",
        "best": None,
    }
    if spec.select_best and trainer.best is not None:
        from sb3_irrl.experiments.methods import load_model

        best_model = load_model(spec.method_info, os.path.join(spec.run_dir, "best_model.zip"))
        best = evaluate_navigation(best_model, trainer.eval_env, n_episodes=spec.final_episodes)
        record["best"] = {
            **trainer.best,
            "final": metrics_dict(best),
            "final_episodes": episodes_compact(best),
            "model": "best_model.zip",
        }
    final_eval_s = time.perf_counter() - start
    timing: dict[str, Any] = dict(trainer.timing)
    timing["final_eval_s"] = final_eval_s
    timing["total_s"] = timing["train_s"] + timing["eval_s"] + timing["checkpoint_s"] + final_eval_s
    timing["steps_per_s"] = record["steps"] / timing["train_s"] if timing["train_s"] > 0 else None
    timing["resumes"] = trainer.resumes
    timing["wall_s_last_session"] = time.perf_counter() - wall
    if trainer.batch_size > 1:
        timing["batched_seeds"] = trainer.batch_size  # train_s: the batch's time, shared by its seeds
    record["timing"] = timing
    write_json(os.path.join(spec.run_dir, "run.json"), record)
    trainer.write_progress("done")
    remove_checkpoints(spec.run_dir)
    log(
        f"[{spec.method}/{spec.human_policy}/seed{spec.seed}] done: {trainer.episodes} episodes, {record['steps']} steps, "
        f"{spec.final_episodes} test cases: success {record['final']['success_rate']:.3f} "
        f"return {record['final']['return']:.3f} ({timing['total_s']:.0f} s)"
    )
    return dict(jsonable(record))  # as in run.json


def _default_log(line: str) -> None:
    print(line, flush=True)


def run_experiment(spec: RunSpec, log: Callable[[str], None] | None = None, force: bool = False) -> dict[str, Any]:
    """Run (or resume) one experiment and write its files; returns the ``run.json`` record.

    A finished run with the same settings is not run again: its record is returned.

    :param spec: what to run
    :param log: where progress lines go (default: print to stdout)
    :param force: delete what the run wrote before (finished or not) and start afresh
    :return: the record written to ``<run_dir>/run.json`` (as read back: plain JSON data, NaN as ``None``)
    :raises RunInterrupted: training was stopped by Ctrl-C (the run can be resumed)
    :raises ValueError: the run folder holds a run made with other settings (and not ``force``)
    """
    import torch

    log = log or _default_log
    torch.set_num_threads(spec.torch_threads)
    wall = time.perf_counter()
    done, header, hp = _prepare(spec, log, force)
    if done is not None:
        return done
    assert hp is not None
    trainer = Trainer(spec, log, hp)
    trainer.build()
    trainer.write_progress("training")
    trainer.train()
    return _finish(trainer, header, wall, log)


def run_seed_batch(
    specs: Sequence[RunSpec], log: Callable[[str], None] | None = None, force: bool = False
) -> list[dict[str, Any]]:
    """Run (or resume) IRRL runs that differ only in their seed as one :class:`~sb3_irrl.algorithms.irrl.BatchedIRRL`.

    Every run writes the files that :func:`run_experiment` writes for it (curve, checkpoints, ``model.zip``,
    ``run.json``), counted by its own training episodes (:func:`~sb3_irrl.experiments.seed_batch.train_batched` states
    the rule); finished runs are skipped, unfinished ones resume from their own checkpoints.

    :param specs: IRRL runs with distinct seeds and otherwise equal settings
    :param log: where progress lines go (default: print to stdout)
    :param force: delete what the runs wrote before and start afresh
    :return: the records, in the order of ``specs``
    :raises RunInterrupted: training was stopped by Ctrl-C (every unfinished run checkpointed; they can be resumed)
    :raises ValueError: the specs are not IRRL runs that differ only in their seed, or a run folder conflicts
    """
    import torch

    from sb3_irrl.experiments.seed_batch import train_batched

    check_seed_batch(specs)
    log = log or _default_log
    torch.set_num_threads(specs[0].torch_threads)
    wall = time.perf_counter()
    records: list[dict[str, Any] | None] = []
    pending: list[tuple[int, Trainer, dict[str, Any]]] = []
    for index, spec in enumerate(specs):
        done, header, hp = _prepare(spec, log, force)
        records.append(done)
        if done is None:
            assert hp is not None
            pending.append((index, Trainer(spec, log, hp), header))
    if pending:
        trainers = [trainer for _, trainer, _ in pending]
        train_batched(trainers)
        for index, trainer, header in pending:
            records[index] = _finish(trainer, header, wall, log)
    return [record for record in records if record is not None]


def check_seed_batch(specs: Sequence[RunSpec]) -> None:
    """
    Refuse runs that one :class:`~sb3_irrl.algorithms.irrl.BatchedIRRL` cannot hold.

    :raises ValueError: no runs, a method other than IRRL, repeated seeds, or settings other than the seed differ
    """
    if not specs:
        raise ValueError("a seed batch needs at least one run")
    for spec in specs:
        if spec.method_info.algo != "irrl":
            raise ValueError(f"only IRRL runs can be batched over seeds, got method {spec.method!r}")
    seeds = [spec.seed for spec in specs]
    if len(set(seeds)) != len(seeds):
        raise ValueError(f"the seeds of a batch must be distinct, got {seeds}")
    first = {**specs[0].budget(), "seed": None, "out": specs[0].out, "torch_threads": specs[0].torch_threads}
    for spec in specs[1:]:
        other = {**spec.budget(), "seed": None, "out": spec.out, "torch_threads": spec.torch_threads}
        if other != first:
            differing = sorted(key for key in first if first[key] != other.get(key))
            raise ValueError(f"the runs of a seed batch may differ only in their seed; they differ in {differing}")


def main(argv: list[str] | None = None) -> int:
    """``python -m sb3_irrl.experiments.runner SPEC.json``: run one spec (a :meth:`RunSpec.to_dict` JSON file)."""
    args = sys.argv[1:] if argv is None else argv
    if len(args) != 1:
        print("usage: python -m sb3_irrl.experiments.runner SPEC.json", file=sys.stderr)
        return 2
    run_experiment(RunSpec.from_dict(read_json(args[0])))
    return 0


if __name__ == "__main__":
    sys.exit(main())
