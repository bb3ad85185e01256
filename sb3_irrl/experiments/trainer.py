"""The training of one run: the episode budget, the curve's evaluation points, checkpoints and resume.

:class:`Trainer` holds the state of one learner's run (the model, the counters, the curve, the best model so far:
also what a checkpoint holds); :func:`~sb3_irrl.experiments.runner.run_experiment` drives it and writes the result.

Learning-rate schedules (rl-zoo3's ``"lin_<v>"``) see the fraction of the **episode** budget left: SB3 computes it
from a step budget, which an episode budget does not have.

:func:`~sb3_irrl.experiments.seed_batch.train_batched` trains several IRRL runs that differ only in their seed as one
:class:`~sb3_irrl.algorithms.irrl.BatchedIRRL`; each run keeps its own :class:`Trainer` and files.
"""

from __future__ import annotations

import math
import os
import shutil
import time
from collections.abc import Callable, Mapping
from typing import TYPE_CHECKING, Any

import numpy as np

from sb3_irrl.experiments.methods import build_envs, build_model, normalize_stats_path
from sb3_irrl.experiments.random_state import ResetRecorder, restore_random_state, save_random_state
from sb3_irrl.experiments.run_files import (
    copy_model_files,
    has_big_buffer,
    latest_checkpoint,
    load_buffer,
    metrics_dict,
    read_json,
    save_buffer,
    save_model,
    save_normalize,
    write_json,
)
from sb3_irrl.experiments.spec import RunInterrupted, RunSpec

if TYPE_CHECKING:
    from sb3_irrl.experiments.hyperparams import ZooHyperparams

__all__ = ["Trainer"]


def _learns_before_next_rollout(model: Any) -> bool:
    """
    Whether ``model`` has learned from every step of an ended episode when its next rollout starts (one-step
    rollouts or rollouts of whole episodes; Stream AC's loop): a checkpoint written then holds all that an
    uninterrupted run would carry on with. Otherwise (PPO's rollouts of ``n_steps``) the checkpoint is written at the
    episode's end, before the learner takes the last step into account.
    """
    from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm
    from stable_baselines3.common.type_aliases import TrainFrequencyUnit

    from sb3_irrl.algorithms.stream_ac import StreamAC

    if isinstance(model, StreamAC):
        return True
    if isinstance(model, OffPolicyAlgorithm):
        train_freq = model.train_freq
        return train_freq.unit == TrainFrequencyUnit.EPISODE or train_freq.frequency == 1  # type: ignore[union-attr]
    return False


# A step budget no run reaches: runs stop on their episode budget.
_UNBOUNDED_STEPS = 10**15


class Trainer:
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
        self._checkpoint_due = False
        self._learn_started = 0.0
        self._paused = 0.0
        #: the number of runs trained together in one BatchedIRRL (1: a separate run)
        self.batch_size = 1

    # ------------------------------------------------------------------------------------------------ evaluation
    def eval_policy(self) -> Any:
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
        metrics = metrics_dict(evaluate_navigation(self.eval_policy(), self.eval_env, n_episodes=spec.eval_episodes))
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
            val = metrics_dict(evaluate_navigation(self.eval_policy(), self.eval_env, n_episodes=n_val, phase="val"))
            entry["val"] = val
            key = (val["success_rate"], val["return"])
            if self.best is None or key > (self.best["val"]["success_rate"], self.best["val"]["return"]):
                self.best = {"episodes": self.episodes, "steps": entry["steps"], "val": val}
                path = os.path.join(spec.run_dir, "best_model.zip")
                save_model(self.model, path)
                save_normalize(self.vec_normalize, path)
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
        self._checkpoint_due = False
        self._bank_training_time()
        start = time.perf_counter()
        run_dir = self.spec.run_dir
        name = f"ckpt-{self.n_evals:05d}-{self.episodes:07d}"
        path = os.path.join(run_dir, name)
        if os.path.isdir(path):
            shutil.rmtree(path)
        os.makedirs(path)
        model_path = os.path.join(path, "model.zip")
        save_model(self.model, model_path)
        save_normalize(self.vec_normalize, model_path)
        if has_big_buffer(self.model):
            save_buffer(self.model.replay_buffer, os.path.join(path, "replay_buffer.npz"))
        best = os.path.join(run_dir, "best_model.zip")
        if self.best is not None and os.path.isfile(best):
            copy_model_files(best, os.path.join(path, "best_model.zip"))
        save_random_state(path, self.model, self.model.env)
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
        if os.path.isfile(buffer) and has_big_buffer(self.model):
            load_buffer(self.model.replay_buffer, buffer)
        best = os.path.join(checkpoint, "best_model.zip")
        if os.path.isfile(best):
            copy_model_files(best, os.path.join(self.spec.run_dir, "best_model.zip"))
        self.episodes = int(state["episodes"])
        self.n_evals = int(state["n_evals"])
        self.curve = list(state["curve"])
        self.best = state["best"]
        self.outcomes = list(state["outcomes"])
        self.timing = {key: float(state["timing"].get(key, 0.0)) for key in self.timing}
        self.resumes = int(state["resumes"]) + 1
        if not restore_random_state(checkpoint, self.model, self.model.env):
            # A checkpoint without its random state: fresh random numbers, reproducible from the checkpoint.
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

    def evaluation_due(self) -> bool:
        """Whether the next finished training episode is a curve point (the networks are read then)."""
        episodes = self.episodes + 1
        return episodes % self.spec.eval_every == 0 or episodes >= self.spec.episodes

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
            final = self.episodes >= spec.episodes
            if final or self.n_evals % spec.checkpoint_every == 0:
                if final or not _learns_before_next_rollout(self.model):
                    self.checkpoint()
                else:
                    self._checkpoint_due = True  # once the learner has learned from this step: on_rollout_start
        now = time.monotonic()
        if now - self._last_progress_write > 2.0:
            self.write_progress("training")
            self._last_progress_write = now

    def on_rollout_start(self) -> None:
        """Write the checkpoint due at the latest episode end, now that the learner has learned from its last step."""
        if self._checkpoint_due:
            self.checkpoint()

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
            env = build_envs(self.method, spec.human_policy, wrapper_overrides=spec.wrapper_kwargs, hp=hp)
            return Monitor(ResetRecorder(env))  # the recorder lets a resume replay the latest reset

        env: Any = DummyVecEnv([make_train_env])
        self.eval_env = build_envs(self.method, spec.human_policy, wrapper_overrides=spec.wrapper_kwargs, hp=hp)
        checkpoint = latest_checkpoint(spec.run_dir)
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

    def _start_training(self) -> bool:
        """The first curve point (and checkpoint) of a fresh run, the progress bar; False if the budget is reached."""
        spec = self.spec
        if self.episodes >= spec.episodes:
            return False
        if self.bar is None and spec.progress_bar:
            from tqdm import tqdm

            self.bar = tqdm(total=spec.episodes, initial=self.episodes, unit="ep", desc=f"{spec.method}/{spec.human_policy}")
        if not self.curve:
            self.evaluate_point()  # the curve starts with the untrained policy (the base, for a residual start)
            self.checkpoint()
        return True

    def _budget_callback(self) -> Any:
        """The callback that counts the training episodes and stops learning at the budget."""
        from stable_baselines3.common.callbacks import BaseCallback

        trainer = self
        budget = self.spec.episodes

        class EpisodeBudget(BaseCallback):
            def _on_step(self) -> bool:
                for done, info in zip(self.locals["dones"], self.locals["infos"]):
                    if done:
                        trainer.on_episode_end(info)
                return trainer.episodes < budget

            def _on_rollout_start(self) -> None:
                trainer.on_rollout_start()

        return EpisodeBudget()

    def _stop_training(self) -> None:
        """Close the bar, bank the training time; a run stopped before its budget checkpoints and is interrupted."""
        if self.bar is not None:
            self.bar.close()
            self.bar = None
        self._bank_training_time()
        self._learn_started = 0.0
        spec = self.spec
        if self.episodes < spec.episodes:  # a deferred Ctrl-C (IRRL) ended learn() early: keep what was learned
            self.checkpoint()
            raise RunInterrupted(f"{spec.method}/{spec.human_policy}/seed{spec.seed} stopped at episode {self.episodes}")

    def train(self) -> None:
        """Train up to the episode budget (nothing to do if the checkpoint is at the budget)."""
        if not self._start_training():
            return
        self._learn_started, self._paused = time.perf_counter(), 0.0
        try:
            self.model.learn(
                total_timesteps=_UNBOUNDED_STEPS,
                callback=self._budget_callback(),
                reset_num_timesteps=self.model.num_timesteps == 0,
                tb_log_name=self.spec.method,
            )
        finally:
            if self.bar is not None:
                self.bar.close()
                self.bar = None
        self._stop_training()
