"""What one run of the benchmark is (:class:`RunSpec`: a method, a pedestrian model, a seed and the budget)."""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field
from typing import Any

from sb3_irrl.envs.task import DEFAULT_HUMAN_POLICY, check_human_policy, refuse_old_names
from sb3_irrl.experiments.methods import METHODS, Method, check_method
from sb3_irrl.experiments.run_files import jsonable

__all__ = ["MAX_CASES", "RUN_FORMAT", "RunInterrupted", "RunSpec"]

#: ``format`` field of ``run.json``.
RUN_FORMAT = "sb3_irrl.experiments/run-1"
#: Number of CrowdNav cases per phase (validation and test seeds are ``k`` and ``1000 + k``).
MAX_CASES = 1000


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
        return jsonable(budget)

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
