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
  budget is reached. A run started again resumes from there (the environment and the random generators are
  reseeded from the checkpoint, so a resumed run is reproducible but not bit-identical to an uninterrupted one);
* ``progress.json`` (episodes done, for progress bars), ``tb/`` (TensorBoard, with ``tensorboard``).

Learning-rate schedules (rl-zoo3's ``"lin_<v>"``) see the fraction of the **episode** budget left: SB3 computes it
from a step budget, which an episode budget does not have.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import sys
import time
from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from sb3_irrl.envs.task import DEFAULT_HUMAN_POLICY, refuse_old_names
from sb3_irrl.experiments.methods import (
    METHODS,
    Method,
    build_envs,
    build_model,
    check_human_policy,
    check_method,
    hyperparams,
    normalize_stats_path,
)

if TYPE_CHECKING:
    from sb3_irrl.experiments.hyperparams import ZooHyperparams

__all__ = ["RUN_FORMAT", "RunInterrupted", "RunSpec", "clear_run", "read_json", "run_experiment", "run_status", "write_json"]

#: ``format`` field of ``run.json``.
RUN_FORMAT = "sb3_irrl.experiments/run-1"
#: Number of CrowdNav cases per phase (validation and test seeds are ``k`` and ``1000 + k``).
MAX_CASES = 1000
# A step budget no run reaches: runs stop on their episode budget.
_UNBOUNDED_STEPS = 10**15


class RunInterrupted(KeyboardInterrupt):
    """Training stopped before its episode budget (Ctrl-C); the last checkpoint lets the run resume."""


@dataclass
class RunSpec:
    """What one run does (everything a worker needs; JSON-friendly).

    :param method: a key of :data:`~sb3_irrl.experiments.methods.METHODS`
    :param human_policy: ``"sfm"`` or ``"orca"``
    :param seed: random seed
    :param episodes: training episodes
    :param eval_every: evaluate every this many training episodes
    :param eval_episodes: test cases per curve point (cases ``0 .. eval_episodes - 1``)
    :param final_episodes: test cases of the final evaluation
    :param select_best: also evaluate on validation cases at every curve point and keep the best model
        (highest validation success rate, then return)
    :param val_episodes: validation cases per point (default ``eval_episodes``)
    :param checkpoint_every: checkpoint every this many evaluations (and at the end of training)
    :param config: zoo YAML file replacing the packaged ``zoo_configs/<algo>.yml``
    :param hyperparams: constructor arguments replacing those of the config (``policy_kwargs`` merged)
    :param wrapper_kwargs: residual-wrapper arguments replacing those of the config
    :param out: output root (the run lives in :attr:`run_dir`)
    :param tensorboard: write TensorBoard logs to ``<run_dir>/tb``
    :param progress_bar: show a tqdm bar over the training episodes
    :param verbose: 0 quiet, 1 one line per evaluation, 2 also SB3's own logs
    :param torch_threads: ``torch.set_num_threads`` of the run
    """

    method: str
    human_policy: str = DEFAULT_HUMAN_POLICY
    seed: int = 0
    episodes: int = 1000
    eval_every: int = 100
    eval_episodes: int = 100
    final_episodes: int = 500
    select_best: bool = False
    val_episodes: int | None = None
    checkpoint_every: int = 1
    config: str | None = None
    hyperparams: dict[str, Any] = field(default_factory=dict)
    wrapper_kwargs: dict[str, Any] = field(default_factory=dict)
    out: str = "results/experiments"
    tensorboard: bool = False
    progress_bar: bool = False
    verbose: int = 1
    torch_threads: int = 1

    def __new__(cls, *args: Any, **kwargs: Any) -> RunSpec:
        refuse_old_names(kwargs, "RunSpec")
        return super().__new__(cls)

    def __post_init__(self) -> None:
        check_method(self.method)
        check_human_policy(self.human_policy)
        for name in ("episodes", "eval_every", "eval_episodes", "final_episodes", "checkpoint_every", "torch_threads"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value <= 0:
                raise ValueError(f"{name} must be a positive integer, got {value!r}")
        if self.val_episodes is not None and (not isinstance(self.val_episodes, int) or self.val_episodes <= 0):
            raise ValueError(f"val_episodes must be a positive integer, got {self.val_episodes!r}")
        for name in ("eval_episodes", "final_episodes", "val_episodes"):
            value = getattr(self, name)
            if value is not None and value > MAX_CASES:
                raise ValueError(f"{name} = {value}: CrowdNav has {MAX_CASES} cases per phase")
        if not isinstance(self.seed, int) or isinstance(self.seed, bool):
            raise ValueError(f"seed must be an integer, got {self.seed!r}")
        if not isinstance(self.hyperparams, dict) or not isinstance(self.wrapper_kwargs, dict):
            raise ValueError("hyperparams and wrapper_kwargs must be dicts")

    @property
    def method_info(self) -> Method:
        """The :class:`~sb3_irrl.experiments.methods.Method` of this run."""
        return METHODS[self.method]

    @property
    def run_dir(self) -> str:
        """``<out>/runs/<human_policy>/<method>/seed<seed>``."""
        return os.path.join(self.out, "runs", self.human_policy, self.method, f"seed{self.seed}")

    def budget(self) -> dict[str, Any]:
        """The settings that define the result: a finished run or a checkpoint is reused only if they match."""
        keys = ["method", "human_policy", "seed", "episodes", "eval_every", "eval_episodes", "final_episodes"]
        keys += ["select_best", "val_episodes", "config", "hyperparams", "wrapper_kwargs"]
        values = asdict(self)
        budget = {key: values[key] for key in keys}
        if not self.select_best:
            budget["val_episodes"] = None
        elif budget["val_episodes"] is None:
            budget["val_episodes"] = self.eval_episodes
        if self.method_info.algo is None:  # the base controller does not train: only its evaluation sizes matter
            for key in ("episodes", "eval_every", "hyperparams", "wrapper_kwargs", "config"):
                budget[key] = None
        return _jsonable(budget)

    def to_dict(self) -> dict[str, Any]:
        """All fields as a JSON-friendly dict (:meth:`from_dict` reverses it)."""
        return asdict(self)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> RunSpec:
        """A spec from :meth:`to_dict`'s output; unknown keys raise ``ValueError``."""
        refuse_old_names(data, "RunSpec")
        known = set(cls.__dataclass_fields__)
        unknown = sorted(set(data) - known)
        if unknown:
            raise ValueError(f"unknown RunSpec fields {unknown}")
        return cls(**dict(data))


# --------------------------------------------------------------------------------------------------- JSON files
def _jsonable(value: Any) -> Any:
    """Plain JSON data: non-finite floats -> None, numpy scalars -> Python, other objects -> their repr."""
    if isinstance(value, Mapping):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value) if math.isfinite(value) else None
    if value is None or isinstance(value, str):
        return value
    if isinstance(value, type):
        return f"{value.__module__}.{value.__qualname__}"
    return repr(value)


def write_json(path: str, data: Any) -> None:
    """Write ``data`` as JSON atomically (temporary file + rename); NaN/inf become ``null``."""
    tmp = f"{path}.tmp{os.getpid()}"
    with open(tmp, "w", encoding="utf-8") as file:
        json.dump(_jsonable(data), file, indent=1, allow_nan=False)
        file.write("\n")
    os.replace(tmp, path)


def read_json(path: str) -> Any:
    """Read a JSON file written by :func:`write_json` (files of earlier versions: see :func:`_upgrade`)."""
    with open(path, encoding="utf-8") as file:
        return _upgrade(json.load(file))


def _upgrade(data: Any) -> Any:
    """Files written by earlier versions name the pedestrian model ``pedestrians``: read it as ``human_policy``."""
    if isinstance(data, dict):
        data = {("human_policy" if key == "pedestrians" else key): _upgrade(value) for key, value in data.items()}
    return data


def _metrics(result: Any) -> dict[str, Any]:
    return dict(result.as_dict())


def _episodes_compact(result: Any) -> list[dict[str, Any]]:
    """Per-episode outcome, duration and return of a :class:`~sb3_irrl.evaluation.NavigationMetrics`."""
    return [
        {"case": r.case, "outcome": r.outcome, "time": r.time, "return": r.discounted_return, "min_dist": r.min_dist}
        for r in result.episodes
    ]


# ---------------------------------------------------------------------------------------------------- run status
def run_status(spec: RunSpec) -> str:
    """``"done"`` (``run.json`` with the same budget), ``"resume"`` (a checkpoint), ``"new"``, or ``"conflict"`` (a
    finished run or a checkpoint made with other settings: remove it or choose another ``out``)."""
    path = os.path.join(spec.run_dir, "run.json")
    if os.path.isfile(path):
        try:
            record = read_json(path)
        except (OSError, ValueError):
            return "new"
        return "done" if record.get("config", {}).get("budget") == spec.budget() else "conflict"
    checkpoint = _latest_checkpoint(spec.run_dir)
    if checkpoint is not None:
        try:
            state = read_json(os.path.join(checkpoint, "state.json"))
        except (OSError, ValueError):
            return "new"
        return "resume" if state.get("budget") == spec.budget() else "conflict"
    return "new"


def _latest_checkpoint(run_dir: str) -> str | None:
    pointer = os.path.join(run_dir, "checkpoint.json")
    if not os.path.isfile(pointer):
        return None
    try:
        name = read_json(pointer)["dir"]
    except (OSError, ValueError, KeyError):
        return None
    path = os.path.join(run_dir, name)
    return path if os.path.isfile(os.path.join(path, "state.json")) else None


def _remove_checkpoints(run_dir: str) -> None:
    pointer = os.path.join(run_dir, "checkpoint.json")
    if os.path.exists(pointer):
        os.remove(pointer)
    for name in os.listdir(run_dir):
        if name.startswith("ckpt-"):
            shutil.rmtree(os.path.join(run_dir, name), ignore_errors=True)


# ------------------------------------------------------------------------------------------------ replay buffers
_BUFFER_FIELDS = ("observations", "next_observations", "actions", "rewards", "dones", "timeouts")


def _save_buffer(buffer: Any, path: str) -> None:
    """Save the filled part of an SB3 (Dict)ReplayBuffer (``save_replay_buffer`` would write all of it)."""
    n = buffer.buffer_size if buffer.full else buffer.pos
    arrays: dict[str, np.ndarray] = {}
    for name in _BUFFER_FIELDS:
        value = getattr(buffer, name, None)
        if isinstance(value, dict):
            for key, array in value.items():
                arrays[f"{name}__{key}"] = array[:n]
        elif isinstance(value, np.ndarray):
            arrays[name] = value[:n]
    np.savez(path, _pos=np.array(buffer.pos), _full=np.array(buffer.full), **arrays)  # type: ignore[arg-type]


def _load_buffer(buffer: Any, path: str) -> None:
    with np.load(path) as data:
        for key in data.files:
            if key.startswith("_"):
                continue
            name, _, sub = key.partition("__")
            target = getattr(buffer, name)
            array = target[sub] if sub else target
            array[: len(data[key])] = data[key]
        buffer.pos = int(data["_pos"])
        buffer.full = bool(data["_full"])


def _has_big_buffer(model: Any) -> bool:
    buffer = getattr(model, "replay_buffer", None)
    return buffer is not None and getattr(buffer, "buffer_size", 1) > 1


# ------------------------------------------------------------------------------------------------------ training
def _save_model(model: Any, path: str) -> None:
    """``model.save`` without the episode-progress hook (an instance attribute SB3 would try to pickle)."""
    hook = model.__dict__.pop("_update_current_progress_remaining", None)
    try:
        tmp = path[:-4] + f".tmp{os.getpid()}.zip"
        model.save(tmp)
        os.replace(tmp, path)
    finally:
        if hook is not None:
            model._update_current_progress_remaining = hook


def _save_normalize(vec_normalize: Any, model_path: str) -> None:
    if vec_normalize is not None:
        vec_normalize.save(normalize_stats_path(model_path))


def _copy_model_files(source_zip: str, target_zip: str) -> None:
    shutil.copyfile(source_zip, target_zip)
    stats = normalize_stats_path(source_zip)
    if os.path.isfile(stats):
        shutil.copyfile(stats, normalize_stats_path(target_zip))


class _Trainer:
    """The state of one training run (also what a checkpoint holds)."""

    def __init__(self, spec: RunSpec, log: Callable[[str], None], hp: ZooHyperparams) -> None:
        self.spec = spec
        self.hp = hp
        self.method = spec.method_info
        self.log = log
        self.episodes = 0
        self.n_evals = 0
        self.curve: list[dict[str, Any]] = []
        self.best: dict[str, Any] | None = None
        self.outcomes: list[float] = []  # training-episode successes since the last evaluation
        self.timing = {"train_s": 0.0, "eval_s": 0.0, "checkpoint_s": 0.0}
        self.resumes = 0
        self.model: Any = None
        self.vec_normalize: Any = None
        self.eval_env: Any = None
        self.bar: Any = None
        self._last_progress_write = 0.0
        self._learn_started = 0.0
        self._paused = 0.0

    # ------------------------------------------------------------------------------------------------ evaluation
    def _eval_policy(self) -> Any:
        if self.vec_normalize is None:
            return self.model
        from sb3_irrl.experiments.methods import NormalizedPolicy

        return NormalizedPolicy(self.model, self.vec_normalize)

    def evaluate_point(self) -> None:
        """One curve point: test cases ``0 .. eval_episodes - 1`` (and validation cases with ``select_best``)."""
        from sb3_irrl.evaluation import evaluate_navigation

        start = time.perf_counter()
        spec = self.spec
        train_s = self.timing["train_s"] + self._training_time()
        training_mode = bool(self.model.policy.training)
        metrics = _metrics(evaluate_navigation(self._eval_policy(), self.eval_env, n_episodes=spec.eval_episodes))
        recent = self.outcomes
        entry: dict[str, Any] = {
            "episodes": self.episodes,
            "steps": int(self.model.num_timesteps),
            "train_s": train_s,
            "train_success": float(np.mean(recent)) if recent else None,
            **metrics,
        }
        self.outcomes = []
        if spec.select_best:
            n_val = spec.val_episodes or spec.eval_episodes
            val = _metrics(evaluate_navigation(self._eval_policy(), self.eval_env, n_episodes=n_val, phase="val"))
            entry["val"] = val
            key = (val["success_rate"], val["return"])
            if self.best is None or key > (self.best["val"]["success_rate"], self.best["val"]["return"]):
                self.best = {"episodes": self.episodes, "steps": entry["steps"], "val": val}
                path = os.path.join(spec.run_dir, "best_model.zip")
                _save_model(self.model, path)
                _save_normalize(self.vec_normalize, path)
        self.curve.append(entry)
        self.n_evals += 1
        self._log_tensorboard(entry)
        if spec.verbose >= 1:
            val_text = f", val success {entry['val']['success_rate']:.3f}" if "val" in entry else ""
            self.log(
                f"[{spec.method}/{spec.human_policy}/seed{spec.seed}] ep {self.episodes:6d} steps {entry['steps']:8d} "
                f"success {metrics['success_rate']:.3f} collision {metrics['collision_rate']:.3f} "
                f"time {metrics['nav_time']:.2f} return {metrics['return']:.3f}{val_text}"
            )
        self.model.policy.set_training_mode(training_mode)  # predict() switched it off
        self.timing["eval_s"] += time.perf_counter() - start

    def _log_tensorboard(self, entry: dict[str, Any]) -> None:
        logger = getattr(self.model, "_logger", None)
        if logger is None or not self.spec.tensorboard:
            return
        for key in ("success_rate", "collision_rate", "timeout_rate", "nav_time", "return"):
            value = entry[key]
            if value is not None and math.isfinite(value):
                logger.record(f"eval/{key}", value)
        logger.record("eval/episodes", self.episodes)
        if "val" in entry:
            logger.record("eval/val_success_rate", entry["val"]["success_rate"])
            logger.record("eval/val_return", entry["val"]["return"])
        logger.dump(step=int(self.model.num_timesteps))

    # ------------------------------------------------------------------------------------------------ checkpoints
    def _state(self) -> dict[str, Any]:
        return {
            "budget": self.spec.budget(),
            "episodes": self.episodes,
            "steps": int(self.model.num_timesteps),
            "n_evals": self.n_evals,
            "curve": self.curve,
            "best": self.best,
            "outcomes": self.outcomes,
            "timing": self.timing,
            "resumes": self.resumes,
            "time": time.time(),
        }

    def checkpoint(self) -> None:
        """Write ``ckpt-<n>/`` (model, buffer, statistics, state), point ``checkpoint.json`` at it, drop older ones."""
        self._bank_training_time()
        start = time.perf_counter()
        run_dir = self.spec.run_dir
        name = f"ckpt-{self.n_evals:05d}-{self.episodes:07d}"
        path = os.path.join(run_dir, name)
        if os.path.isdir(path):
            shutil.rmtree(path)
        os.makedirs(path)
        model_path = os.path.join(path, "model.zip")
        _save_model(self.model, model_path)
        _save_normalize(self.vec_normalize, model_path)
        if _has_big_buffer(self.model):
            _save_buffer(self.model.replay_buffer, os.path.join(path, "replay_buffer.npz"))
        best = os.path.join(run_dir, "best_model.zip")
        if self.best is not None and os.path.isfile(best):
            _copy_model_files(best, os.path.join(path, "best_model.zip"))
        self.timing["checkpoint_s"] += time.perf_counter() - start
        write_json(os.path.join(path, "state.json"), self._state())
        write_json(os.path.join(run_dir, "checkpoint.json"), {"dir": name})
        for other in os.listdir(run_dir):
            if other.startswith("ckpt-") and other != name:
                shutil.rmtree(os.path.join(run_dir, other), ignore_errors=True)
        self._paused += time.perf_counter() - start

    def restore(self, checkpoint: str, env: Any) -> None:
        """Load the model and the counters of ``checkpoint`` (a ``ckpt-<n>`` folder)."""
        state = read_json(os.path.join(checkpoint, "state.json"))
        if state["budget"] != self.spec.budget():
            raise ValueError(
                f"the checkpoint in {self.spec.run_dir} was made with other settings ({state['budget']}); "
                "remove the folder or choose another output folder"
            )
        algo_class = self.hp.algo_class
        model_path = os.path.join(checkpoint, "model.zip")
        stats = normalize_stats_path(model_path)
        if os.path.isfile(stats):
            from stable_baselines3.common.vec_env import VecNormalize

            env = VecNormalize.load(stats, env.venv if isinstance(env, VecNormalize) else env)
            self.vec_normalize = env
        tensorboard_log = os.path.join(self.spec.run_dir, "tb") if self.spec.tensorboard else None
        self.model = algo_class.load(model_path, env=env, device="cpu", tensorboard_log=tensorboard_log)
        buffer = os.path.join(checkpoint, "replay_buffer.npz")
        if os.path.isfile(buffer) and _has_big_buffer(self.model):
            _load_buffer(self.model.replay_buffer, buffer)
        best = os.path.join(checkpoint, "best_model.zip")
        if os.path.isfile(best):
            _copy_model_files(best, os.path.join(self.spec.run_dir, "best_model.zip"))
        self.episodes = int(state["episodes"])
        self.n_evals = int(state["n_evals"])
        self.curve = list(state["curve"])
        self.best = state["best"]
        self.outcomes = list(state["outcomes"])
        self.timing = {key: float(state["timing"].get(key, 0.0)) for key in self.timing}
        self.resumes = int(state["resumes"]) + 1
        # A fresh episode stream and fresh random numbers, reproducible from the checkpoint.
        seed = int(np.random.SeedSequence([self.spec.seed, self.episodes, self.resumes]).generate_state(1)[0] % 2**31)
        self.model.set_random_seed(seed)
        self.model._last_obs = None  # learn() resets the environment: the checkpoint is at an episode boundary

    # -------------------------------------------------------------------------------------------------- learning
    def _training_time(self) -> float:
        """Seconds spent in ``learn()`` since the last banking, without evaluations and checkpoints."""
        if not self._learn_started:
            return 0.0
        return time.perf_counter() - self._learn_started - self._paused

    def _bank_training_time(self) -> None:
        self.timing["train_s"] += self._training_time()
        if self._learn_started:
            self._learn_started, self._paused = time.perf_counter(), 0.0

    def on_episode_end(self, info: Mapping[str, Any]) -> None:
        """Count a finished training episode; evaluate / checkpoint when due."""
        self.episodes += 1
        self.outcomes.append(float(bool(info.get("is_success", False))))
        if self.bar is not None:
            self.bar.update(1)
        spec = self.spec
        if self.episodes % spec.eval_every == 0 or self.episodes >= spec.episodes:
            pause = time.perf_counter()
            self.evaluate_point()
            self._paused += time.perf_counter() - pause
            if self.episodes >= spec.episodes or self.n_evals % spec.checkpoint_every == 0:
                self.checkpoint()
        now = time.monotonic()
        if now - self._last_progress_write > 2.0:
            self.write_progress("training")
            self._last_progress_write = now

    def write_progress(self, status: str) -> None:
        """``progress.json``: episodes done of the budget (read by the benchmark's progress bar)."""
        write_json(
            os.path.join(self.spec.run_dir, "progress.json"),
            {"status": status, "episodes": self.episodes, "budget": self.spec.episodes, "time": time.time()},
        )

    def _progress_hook(self, num_timesteps: int, total_timesteps: int) -> None:
        # Replaces BaseAlgorithm._update_current_progress_remaining: schedules follow the episode budget.
        self.model._current_progress_remaining = max(0.0, 1.0 - self.episodes / self.spec.episodes)

    def build(self) -> None:
        """A fresh model, or the one of the latest checkpoint."""
        from stable_baselines3.common.monitor import Monitor
        from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

        spec = self.spec
        hp = self.hp

        def make_train_env() -> Any:
            return Monitor(build_envs(self.method, spec.human_policy, wrapper_overrides=spec.wrapper_kwargs, hp=hp))

        env: Any = DummyVecEnv([make_train_env])
        self.eval_env = build_envs(self.method, spec.human_policy, wrapper_overrides=spec.wrapper_kwargs, hp=hp)
        checkpoint = _latest_checkpoint(spec.run_dir)
        if checkpoint is not None:
            self.restore(checkpoint, env)
            self.log(f"[{spec.method}/{spec.human_policy}/seed{spec.seed}] resumed at episode {self.episodes} ({checkpoint})")
        else:
            if hp.normalize:
                env = VecNormalize(env, **hp.normalize_kwargs)
                self.vec_normalize = env
            tensorboard_log = os.path.join(spec.run_dir, "tb") if spec.tensorboard else None
            self.model = build_model(
                self.method,
                env,
                human_policy=spec.human_policy,
                seed=spec.seed,
                overrides=spec.hyperparams,
                tensorboard_log=tensorboard_log,
                verbose=1 if spec.verbose >= 2 else 0,
                hp=hp,
            )
        self.model._update_current_progress_remaining = self._progress_hook
        self._progress_hook(0, 0)

    def train(self) -> None:
        """Train up to the episode budget (nothing to do if the checkpoint is at the budget)."""
        from stable_baselines3.common.callbacks import BaseCallback

        trainer = self
        spec = self.spec

        class EpisodeBudget(BaseCallback):
            def _on_step(self) -> bool:
                for done, info in zip(self.locals["dones"], self.locals["infos"]):
                    if done:
                        trainer.on_episode_end(info)
                return trainer.episodes < spec.episodes

        if self.episodes >= spec.episodes:
            return
        if self.bar is None and spec.progress_bar:
            from tqdm import tqdm

            self.bar = tqdm(total=spec.episodes, initial=self.episodes, unit="ep", desc=f"{spec.method}/{spec.human_policy}")
        if not self.curve:
            self.evaluate_point()  # the curve starts with the untrained policy (the base, for a residual start)
            self.checkpoint()
        self._learn_started, self._paused = time.perf_counter(), 0.0
        try:
            self.model.learn(
                total_timesteps=_UNBOUNDED_STEPS,
                callback=EpisodeBudget(),
                reset_num_timesteps=self.model.num_timesteps == 0,
                tb_log_name=spec.method,
            )
        finally:
            if self.bar is not None:
                self.bar.close()
                self.bar = None
        self._bank_training_time()
        self._learn_started = 0.0
        if self.episodes < spec.episodes:  # a deferred Ctrl-C (IRRL) ended learn() early: keep what was learned
            self.checkpoint()
            raise RunInterrupted(f"{spec.method}/{spec.human_policy}/seed{spec.seed} stopped at episode {self.episodes}")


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
        "curve_reference": _metrics(reference),
        "final": _metrics(final),
        "final_episodes": _episodes_compact(final),
    }
    if spec.select_best:
        val = evaluate_navigation(policy, env, n_episodes=spec.val_episodes or spec.eval_episodes, phase="val")
        record["val_reference"] = _metrics(val)
    elapsed = time.perf_counter() - start
    record["timing"] = {"final_eval_s": elapsed, "total_s": elapsed}
    log(
        f"[sfm/{spec.human_policy}] {spec.final_episodes} test cases: success {record['final']['success_rate']:.3f} "
        f"return {record['final']['return']:.3f} ({elapsed:.1f} s)"
    )
    return record


def clear_run(spec: RunSpec) -> None:
    """Delete everything a run wrote (its whole :attr:`RunSpec.run_dir`)."""
    if os.path.isdir(spec.run_dir):
        shutil.rmtree(spec.run_dir)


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

    def default_log(line: str) -> None:
        print(line, flush=True)

    log = log or default_log
    torch.set_num_threads(spec.torch_threads)
    if force:
        clear_run(spec)
    status = run_status(spec)
    if status == "conflict":
        raise ValueError(
            f"{spec.run_dir} holds a run made with other settings; remove it, choose another output folder or use --force"
        )
    if status == "done":
        log(f"[{spec.method}/{spec.human_policy}/seed{spec.seed}] finished already: {spec.run_dir}/run.json")
        return dict(read_json(os.path.join(spec.run_dir, "run.json")))
    os.makedirs(spec.run_dir, exist_ok=True)
    wall = time.perf_counter()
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
        return dict(_jsonable(record))

    from sb3_irrl.evaluation import evaluate_navigation

    assert hp is not None
    trainer = _Trainer(spec, log, hp)
    trainer.build()
    trainer.write_progress("training")
    trainer.train()

    trainer.write_progress("final evaluation")
    start = time.perf_counter()
    final = evaluate_navigation(trainer._eval_policy(), trainer.eval_env, n_episodes=spec.final_episodes)
    model_path = os.path.join(spec.run_dir, "model.zip")
    _save_model(trainer.model, model_path)
    _save_normalize(trainer.vec_normalize, model_path)
    record = {
        **header,
        "episodes": trainer.episodes,
        "steps": int(trainer.model.num_timesteps),
        "curve": trainer.curve,
        "final": _metrics(final),
        "final_episodes": _episodes_compact(final),
        "model": "model.zip",
        "best": None,
    }
    if spec.select_best and trainer.best is not None:
        from sb3_irrl.experiments.methods import load_model

        best_model = load_model(spec.method_info, os.path.join(spec.run_dir, "best_model.zip"))
        best = evaluate_navigation(best_model, trainer.eval_env, n_episodes=spec.final_episodes)
        record["best"] = {
            **trainer.best,
            "final": _metrics(best),
            "final_episodes": _episodes_compact(best),
            "model": "best_model.zip",
        }
    final_eval_s = time.perf_counter() - start
    timing: dict[str, Any] = dict(trainer.timing)
    timing["final_eval_s"] = final_eval_s
    timing["total_s"] = timing["train_s"] + timing["eval_s"] + timing["checkpoint_s"] + final_eval_s
    timing["steps_per_s"] = record["steps"] / timing["train_s"] if timing["train_s"] > 0 else None
    timing["resumes"] = trainer.resumes
    timing["wall_s_last_session"] = time.perf_counter() - wall
    record["timing"] = timing
    write_json(os.path.join(spec.run_dir, "run.json"), record)
    trainer.write_progress("done")
    _remove_checkpoints(spec.run_dir)
    log(
        f"[{spec.method}/{spec.human_policy}/seed{spec.seed}] done: {trainer.episodes} episodes, {record['steps']} steps, "
        f"{spec.final_episodes} test cases: success {record['final']['success_rate']:.3f} "
        f"return {record['final']['return']:.3f} ({timing['total_s']:.0f} s)"
    )
    return dict(_jsonable(record))  # as in run.json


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
