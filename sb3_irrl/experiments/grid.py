"""The Table I grid (methods x pedestrian models x seeds) in parallel: local worker processes or a Ray cluster.

Every run writes its own files as soon as it finishes (:mod:`sb3_irrl.experiments.runner`); a grid started again
skips the finished runs (``run.json`` with the same settings) and resumes the unfinished ones from their last
checkpoint. A worker that dies (killed, out of memory) takes only its own run down: the pool is rebuilt and the run
resumes from its checkpoint, at most ``retries`` times.

* ``backend="process"``: a pool of ``jobs`` spawned worker processes, one torch thread each, each run's output in
  ``<run_dir>/log.txt``.
* ``batch_seeds=True``: the IRRL runs of one method and pedestrian model that differ only in their seed are one
  task, trained as one :class:`~sb3_irrl.algorithms.irrl.BatchedIRRL`
  (:func:`~sb3_irrl.experiments.runner.run_seed_batch`: every run writes its own files); the batch's output goes
  to the first run's ``log.txt``.
* ``backend="ray"``: the same runs as Ray tasks (one CPU each) on a local Ray instance with ``jobs`` CPUs, or on the
  cluster at ``ray_address``. The output folder must then be on a file system that every node sees, and
  ``sb3_irrl`` must be installed on every node.
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys
import threading
import time
import traceback
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

from sb3_irrl.experiments.methods import METHODS, check_human_policy, check_method
from sb3_irrl.experiments.runner import RunSpec, clear_run, read_json, run_experiment, run_seed_batch, run_status

__all__ = ["GridResult", "grid_specs", "run_grid"]


def grid_specs(
    methods: Sequence[str],
    human_policy: Sequence[str],
    seeds: Sequence[int],
    **settings: Any,
) -> list[RunSpec]:
    """The runs of a grid, in table order. The base controller (``sfm``) is deterministic: one run (first seed).

    :param methods: method keys (see :data:`~sb3_irrl.experiments.methods.METHODS`)
    :param human_policy: pedestrian models (``"sfm"``, ``"orca"``)
    :param seeds: training seeds
    :param settings: the other :class:`~sb3_irrl.experiments.runner.RunSpec` fields (episodes, out, ...)
    """
    if not methods or not human_policy or not seeds:
        raise ValueError("a grid needs at least one method, one pedestrian model and one seed")
    for name in methods:
        check_method(name)
    for name in human_policy:
        check_human_policy(name)
    if len(set(seeds)) != len(seeds):
        raise ValueError(f"seeds must be distinct, got {list(seeds)}")
    ordered = [m for m in METHODS if m in methods]
    specs = []
    for crowd in dict.fromkeys(human_policy):
        for method in ordered:
            for seed in seeds[:1] if METHODS[method].algo is None else seeds:
                specs.append(RunSpec(method=method, human_policy=crowd, seed=int(seed), **settings))
    return specs


@dataclass
class GridResult:
    """What a grid did.

    :param finished: runs that finished now
    :param skipped: runs that were already finished
    :param failed: run directory -> error text
    :param seconds: wall time of the grid
    """

    finished: list[RunSpec] = field(default_factory=list)
    skipped: list[RunSpec] = field(default_factory=list)
    failed: dict[str, str] = field(default_factory=dict)
    seconds: float = 0.0

    @property
    def ok(self) -> bool:
        """No run failed."""
        return not self.failed


# -------------------------------------------------------------------------------------------------------- workers
def _worker_init() -> None:
    """Pool worker start: one thread for torch and the numerical libraries (set before torch is imported)."""
    for name in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
        os.environ[name] = "1"
    # a worker must not outlive a killed grid (its run resumes from the checkpoint on the next start)
    from sb3_irrl.common.process import set_parent_death_signal

    set_parent_death_signal()


def execute_spec(spec_dict: dict[str, Any]) -> tuple[str, str]:
    """Run one spec in a worker with its output appended to ``<run_dir>/log.txt``.

    :param spec_dict: :meth:`RunSpec.to_dict` output
    :return: ``("ok", run_dir)`` or ``("failed", traceback)``
    """
    return execute_task([spec_dict])


def execute_task(spec_dicts: list[dict[str, Any]]) -> tuple[str, str]:
    """Run one spec, or a seed batch of IRRL specs, in a worker with its output appended to the first run's
    ``log.txt``.

    :param spec_dicts: :meth:`RunSpec.to_dict` outputs
    :return: ``("ok", first run_dir)`` or ``("failed", traceback)``
    """
    specs = [RunSpec.from_dict(spec_dict) for spec_dict in spec_dicts]
    spec = specs[0]
    os.makedirs(spec.run_dir, exist_ok=True)
    log_path = os.path.join(spec.run_dir, "log.txt")
    with open(log_path, "a", encoding="utf-8") as log, contextlib.redirect_stdout(log), contextlib.redirect_stderr(log):
        try:
            if len(specs) == 1:
                run_experiment(spec)
            else:
                run_seed_batch(specs)
        except Exception:
            text = traceback.format_exc()
            print(text, flush=True)
            return "failed", text
    return "ok", spec.run_dir


def _episodes_done(spec: RunSpec) -> int:
    """Training episodes a run has done (from its ``progress.json``); the base controller counts 0."""
    if spec.method_info.algo is None:
        return 0
    try:
        return min(int(read_json(os.path.join(spec.run_dir, "progress.json"))["episodes"]), spec.episodes)
    except (OSError, ValueError, KeyError, TypeError):
        return 0


class _Progress:
    """A tqdm bar over the training episodes of the whole grid (updated from the runs' ``progress.json``)."""

    def __init__(self, specs: Sequence[RunSpec], enabled: bool) -> None:
        self.specs = list(specs)
        self.total = sum(s.episodes for s in specs if s.method_info.algo is not None)
        self.finished: set[str] = set()
        self.bar: Any = None
        if enabled and self.total:
            from tqdm import tqdm

            self.bar = tqdm(total=self.total, unit="ep", desc="benchmark", file=sys.stderr)

    def refresh(self, n_done: int, n_runs: int) -> None:
        if self.bar is None:
            return
        done = sum(
            s.episodes if s.run_dir in self.finished else _episodes_done(s)
            for s in self.specs
            if s.method_info.algo is not None
        )
        self.bar.n = done
        self.bar.set_postfix_str(f"runs {n_done}/{n_runs}", refresh=False)
        self.bar.refresh()

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def _record(
    result: GridResult, progress: _Progress, spec: RunSpec, status: str, text: str, log: Callable[[str], None]
) -> None:
    """Book one finished task (ok or failed) of either backend."""
    if status == "ok":
        result.finished.append(spec)
        progress.finished.add(spec.run_dir)
        log(f"finished {spec.run_dir}")
    else:
        result.failed[spec.run_dir] = text
        log(f"FAILED {spec.run_dir} (see its log.txt):\n{text}")


def _tasks(todo: Sequence[RunSpec], batch_seeds: bool) -> list[list[RunSpec]]:
    """The worker tasks: one per run, or (``batch_seeds``) one per seed batch of IRRL runs."""
    if not batch_seeds:
        return [[spec] for spec in todo]
    groups: dict[tuple[str, str], list[RunSpec]] = {}
    tasks: list[list[RunSpec]] = []
    for spec in todo:
        if spec.method_info.algo == "irrl":
            key = (spec.method, spec.human_policy)
            if key not in groups:
                groups[key] = []
                tasks.append(groups[key])
            groups[key].append(spec)
        else:
            tasks.append([spec])
    return tasks


def _run_processes(
    todo: list[list[RunSpec]],
    jobs: int,
    result: GridResult,
    progress: _Progress,
    log: Callable[[str], None],
    retries: int,
) -> None:
    import multiprocessing
    from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
    from concurrent.futures.process import BrokenProcessPool

    pending = list(todo)
    restarts = 0
    n_runs = sum(len(task) for task in todo) + len(result.skipped)
    context = multiprocessing.get_context("spawn")  # no fork of a process holding torch threads
    while pending:
        broken = False
        pool = ProcessPoolExecutor(max_workers=jobs, mp_context=context, initializer=_worker_init)
        try:
            futures: dict[Future[tuple[str, str]], list[RunSpec]] = {
                pool.submit(execute_task, [s.to_dict() for s in task]): task for task in pending
            }
            pending = []
            while futures:
                done, _ = wait(list(futures), timeout=1.0, return_when=FIRST_COMPLETED)
                for future in done:
                    task = futures.pop(future)
                    try:
                        status, text = future.result()
                    except BrokenProcessPool:  # a worker died: every run still in the pool is stopped
                        broken = True
                        pending.append(task)
                        continue
                    except Exception as error:  # e.g. a result that could not be sent back
                        status, text = "failed", f"{type(error).__name__}: {error}"
                    for spec in task:
                        _record(result, progress, spec, status, text, log)
                progress.refresh(len(result.finished) + len(result.skipped), n_runs)
        except BaseException:  # Ctrl-C: stop the workers now (their runs resume from their checkpoints)
            processes = getattr(pool, "_processes", None) or {}  # CPython's pid -> Process (no public API)
            for process in list(processes.values()):
                process.terminate()
            pool.shutdown(wait=False, cancel_futures=True)
            raise
        pool.shutdown(wait=True)
        if broken and pending:
            restarts += 1
            if restarts > retries * len(todo):
                for spec in (spec for task in pending for spec in task):
                    result.failed[spec.run_dir] = "worker processes died (killed or out of memory) too often"
                return
            log(f"a worker process died: restarting the pool for {len(pending)} runs (they resume from their checkpoints)")


def _run_ray(
    todo: list[list[RunSpec]],
    jobs: int,
    result: GridResult,
    progress: _Progress,
    log: Callable[[str], None],
    address: str | None,
    retries: int,
) -> None:
    try:
        import ray
    except ImportError as error:
        raise ValueError("--backend ray needs Ray: pip install 'sb3_irrl[ray]'") from error

    started = False
    # ray.init installs its own signal handlers; restore the caller's when Ray is shut down again (a library call
    # must not leave, e.g., a SIGINT handler behind that swallows the next Ctrl-C)
    handlers = {sig: signal.getsignal(sig) for sig in (signal.SIGINT, signal.SIGTERM)}
    if not ray.is_initialized():
        if address:
            ray.init(address=address, log_to_driver=False)
        else:
            ray.init(num_cpus=jobs, include_dashboard=False, log_to_driver=False)
        started = True
    try:
        # A task whose worker dies is retried by Ray (it resumes from its checkpoint).
        remote = ray.remote(num_cpus=1, max_retries=retries)(execute_task)
        refs = {remote.remote([spec.to_dict() for spec in task]): task for task in todo}
        n_runs = sum(len(task) for task in todo) + len(result.skipped)
        while refs:
            ready, _ = ray.wait(list(refs), num_returns=1, timeout=1.0)
            for ref in ready:
                task = refs.pop(ref)
                try:
                    status, text = ray.get(ref)
                except Exception as error:  # the task failed for Ray (worker died too often, node lost)
                    status, text = "failed", f"{type(error).__name__}: {error}"
                for spec in task:
                    _record(result, progress, spec, status, text, log)
            progress.refresh(len(result.finished) + len(result.skipped), n_runs)
    finally:
        if started:
            ray.shutdown()
            if threading.current_thread() is threading.main_thread():
                for sig, handler in handlers.items():
                    if handler is not None:
                        signal.signal(sig, handler)


def run_grid(
    specs: Iterable[RunSpec],
    jobs: int = 1,
    backend: str = "process",
    ray_address: str | None = None,
    progress_bar: bool = True,
    log: Callable[[str], None] | None = None,
    retries: int = 2,
    force: bool = False,
    batch_seeds: bool = False,
) -> GridResult:
    """Run every unfinished spec, ``jobs`` at a time; finished runs are skipped.

    :param specs: the runs (e.g. from :func:`grid_specs`)
    :param jobs: parallel workers (process backend) or CPUs of the local Ray instance
    :param backend: ``"process"`` or ``"ray"``
    :param ray_address: address of an existing Ray cluster (``"auto"``, ``"ray://host:10001"``); ``None`` starts a
        local instance
    :param progress_bar: a tqdm bar over the grid's training episodes on stderr
    :param log: where status lines go (default: stderr)
    :param retries: how often a run whose worker died is restarted (it resumes from its checkpoint); the process pool
        is rebuilt at most ``retries`` times per run of the grid
    :param force: delete what the grid's runs wrote before (finished or not) and run them all afresh
    :param batch_seeds: train the IRRL runs of one method and pedestrian model as one seed batch (one worker)
    :return: finished, skipped and failed runs
    :raises ValueError: a run folder holds a run made with other settings (nothing is started then)
    """

    def default_log(line: str) -> None:
        print(line, file=sys.stderr, flush=True)

    log = log or default_log
    if backend not in ("process", "ray"):
        raise ValueError(f"backend must be 'process' or 'ray', got {backend!r}")
    if isinstance(jobs, bool) or not isinstance(jobs, int) or jobs <= 0:
        raise ValueError(f"jobs must be a positive integer, got {jobs!r}")
    specs = list(specs)
    if len({s.run_dir for s in specs}) != len(specs):
        raise ValueError("the grid holds the same run twice")
    start = time.perf_counter()
    result = GridResult()
    if force:
        for spec in specs:
            clear_run(spec)
    statuses = {s.run_dir: run_status(s) for s in specs}
    conflicts = [d for d, status in statuses.items() if status == "conflict"]
    if conflicts:
        raise ValueError(
            "these folders hold runs made with other settings (another budget?): "
            + ", ".join(conflicts)
            + "; remove them, choose another output folder or use --force"
        )
    todo = [s for s in specs if statuses[s.run_dir] != "done"]
    result.skipped = [s for s in specs if statuses[s.run_dir] == "done"]
    resuming = sum(statuses[s.run_dir] == "resume" for s in todo)
    log(
        f"{len(specs)} runs: {len(result.skipped)} finished already, {resuming} to resume, "
        f"{len(todo) - resuming} to start ({backend} backend, {jobs} jobs)"
    )
    # The base controller's runs are short: first, so that its rows exist early.
    todo.sort(key=lambda s: s.method_info.algo is not None)
    progress = _Progress(specs, progress_bar and bool(todo))
    progress.finished.update(s.run_dir for s in result.skipped)
    try:
        if todo:
            tasks = _tasks(todo, batch_seeds)
            if backend == "process":
                _run_processes(tasks, jobs, result, progress, log, retries)
            else:
                _run_ray(tasks, jobs, result, progress, log, ray_address, retries)
    finally:
        progress.close()
    result.seconds = time.perf_counter() - start
    return result
