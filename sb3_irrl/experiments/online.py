"""Online learning on the robot: evaluate, learn with IRRL, evaluate again, print the paper's Table II.

The workflow of the paper's real-world experiment as one resumable command::

    sb3-irrl online --model pretrained.zip --config robot.yaml --out runs/lab1 \\
        --eval-episodes 50 --learn-episodes 100

(or ``python -m sb3_irrl.experiments.online ...``). Phases: ``before`` (the pre-trained model, deterministic actions,
no learning), ``learn`` (IRRL, one update per control step, stochastic actions), ``after`` (the adapted model,
deterministic). Every episode appends a row to ``episodes.csv`` and records the topics into
``bags/<phase>_<NNN>/`` (rosbag2, through the ``rosbags`` library). After each learning episode the learner is
checkpointed with all its state (networks, optimizers, TD-error statistics, step counter; SB3 ``save``) to
``checkpoints/learner.zip``, written atomically, with the number of episodes it has learned stored inside it.
``state.json`` (also atomic) holds the progress of the evaluation phases. A crash, Ctrl-C or a power loss loses
at most the episode in progress: the same command resumes where it stopped (``--fresh`` refuses to reuse a
non-empty output directory instead). Evaluation episodes that end because an input went stale are repeated.

The environment is :class:`~sb3_irrl.robot.ros_env.RosCrowdNavEnv` wrapped in
:class:`~sb3_irrl.wrappers.ResidualActionWrapper` with the base controller the model was trained with
(``--base-policy``, default SFM) and the model's residual scale. ``--sim-robot`` also starts the simulated robot
(:mod:`sb3_irrl.robot.sim_robot`) with the same configuration, for trying the workflow without hardware.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

from sb3_irrl.evaluation import NavigationMetrics, summarize_episodes
from sb3_irrl.experiments.online_log import (
    CSV_FIELDS,
    PHASES,
    EpisodeLog,
    atomic_write,
    format_table_ii,
    read_rows,
    record_from_row,
    save_model_atomically,
    write_rows,
)
from sb3_irrl.robot.config import RobotConfig, load_config

__all__ = ["CSV_FIELDS", "OnlineSettings", "add_parser", "format_table_ii", "main", "run_online"]


@dataclass
class OnlineSettings:
    """What :func:`run_online` does.

    :param model: the pre-trained IRRL model (``.zip`` saved by SB3)
    :param out_dir: output directory (resumed when it holds a run)
    :param config: robot configuration (path, :class:`RobotConfig` or None for the defaults)
    :param eval_episodes: evaluation episodes before learning
    :param learn_episodes: learning episodes
    :param eval_after: evaluation episodes after learning (None = ``eval_episodes``)
    :param base_policy: base controller name (``"sfm"``, ``"orca"``, ``"linear"`` or ``module:Class``)
    :param base_policy_kwargs: its arguments (``v_pref`` and ``time_step`` default to the environment's)
    :param record_bags: write a rosbag2 bag per episode
    :param environment_label: first column of the table (e.g. ``"virtual pedestrians"``)
    :param seed: seed of the virtual crowds (episode ``k`` of a phase uses ``seed + offset + k``)
    :param sim_robot: also start the simulated robot
    :param fresh: refuse to resume an existing run
    :param verbose: print a line per episode
    :param ros_args: ROS arguments of the nodes (``["--ros-args", "-r", "__ns:=/robot1"]``), the simulated robot's too
    """

    model: str
    out_dir: str
    config: str | RobotConfig | None = None
    eval_episodes: int = 50
    learn_episodes: int = 100
    eval_after: int | None = None
    base_policy: str = "sfm"
    base_policy_kwargs: dict[str, Any] = field(default_factory=dict)
    record_bags: bool = True
    environment_label: str = "virtual pedestrians"
    seed: int = 0
    sim_robot: bool = False
    fresh: bool = False
    verbose: bool = True
    ros_args: list[str] = field(default_factory=list)


# ---------------------------------------------------------------------------------------------- the run
class _StopAtEpisodeEnd:
    """SB3 callback: stop ``learn()`` when the episode ends; log every step."""

    def __init__(self, log: EpisodeLog) -> None:
        from stable_baselines3.common.callbacks import BaseCallback

        outer = self

        class _Callback(BaseCallback):
            def _on_step(self) -> bool:
                info = self.locals["infos"][0]
                reward = float(self.locals["rewards"][0])
                outer.log.add(reward, info)
                return not bool(self.locals["dones"][0])

        self.log = log
        self.callback = _Callback()


def warm_up(wrapped: Any, model: Any) -> None:
    """A throwaway base action and prediction on a made-up observation (the goal 4 m ahead, one person), so that
    numba compiles the base controller and torch runs its first forward now: in the first step of a run that time
    would count against the safety gate's watchdog, which stops the robot and ends the episode.

    :param wrapped: the :class:`~sb3_irrl.wrappers.ResidualActionWrapper` around the robot environment
    :param model: the model whose ``predict`` the run calls
    """
    import numpy as np

    space = wrapped.observation_space
    obs = {key: np.zeros(sub.shape, dtype=sub.dtype) for key, sub in space.spaces.items()}
    obs["robot"][:3] = (4.0, 0.0, 0.0)
    if len(obs["mask"]):
        obs["mask"][0] = 1.0
        obs["humans"][0, :2] = (2.0, 0.5)
    wrapped.base_policy({key: value for key, value in obs.items() if key != "base_action"})
    model.predict(obs, deterministic=True)


def run_online(settings: OnlineSettings, on_episode: Callable[[dict[str, Any]], None] | None = None) -> dict[str, Any]:
    """Run (or resume) the workflow; returns ``{"table": str, "metrics": {...}, "rows": [...]}``.

    :param settings: see :class:`OnlineSettings`
    :param on_episode: called with each finished episode's CSV row
    """
    from sb3_irrl.algorithms.irrl import IRRL
    from sb3_irrl.robot.recorder import BagRecorder, default_topics
    from sb3_irrl.robot.ros_env import RosCrowdNavEnv
    from sb3_irrl.wrappers.residual import ResidualActionWrapper

    s = settings
    if s.eval_episodes < 0 or s.learn_episodes < 0 or (s.eval_after is not None and s.eval_after < 0):
        raise ValueError("episode counts must be >= 0")
    if not os.path.isfile(s.model):
        raise ValueError(f"no pre-trained model at {s.model!r}")
    eval_after = s.eval_episodes if s.eval_after is None else s.eval_after
    cfg = s.config if isinstance(s.config, RobotConfig) else load_config(s.config)
    os.makedirs(s.out_dir, exist_ok=True)
    state_path = os.path.join(s.out_dir, "state.json")
    csv_path = os.path.join(s.out_dir, "episodes.csv")
    ckpt_dir = os.path.join(s.out_dir, "checkpoints")
    ckpt_path = os.path.join(ckpt_dir, "learner.zip")
    os.makedirs(ckpt_dir, exist_ok=True)
    if os.path.exists(state_path) and s.fresh:
        raise ValueError(f"{s.out_dir} already holds a run (state.json); drop --fresh to resume it")
    state: dict[str, Any] = {"version": 1, "model": os.path.abspath(s.model), "done": dict.fromkeys(PHASES, 0)}
    if os.path.exists(state_path):
        with open(state_path, encoding="utf-8") as handle:
            state = json.load(handle)
    log = (lambda text: print(text, flush=True)) if s.verbose else (lambda text: None)

    sim_process = None
    if s.sim_robot:
        from sb3_irrl.robot.launch import module_command

        sim_process = subprocess.Popen(
            module_command(
                "sb3_irrl.robot.sim_robot", ["--config-json", json.dumps(cfg.to_dict()), "--parent-death", *s.ros_args]
            ),
            stdin=subprocess.DEVNULL,
        )
    env = RosCrowdNavEnv(cfg, ros_args=s.ros_args)
    try:
        # the learner: the checkpoint (it knows how many episodes it learned) or the pre-trained model
        source = ckpt_path if os.path.exists(ckpt_path) else s.model
        probe = IRRL.load(source, device="cpu")
        residual_scale = float(probe.action_space.high[0])  # type: ignore[attr-defined]  # the model's bound
        base_kwargs = {"v_pref": env.v_pref, **s.base_policy_kwargs}  # the time step: the wrapper gives the env's
        residual_frame = getattr(probe.policy, "residual_frame", "world")  # the frame the model's critic reads
        wrapped = ResidualActionWrapper(
            env, s.base_policy, residual_scale=residual_scale, base_policy_kwargs=base_kwargs, residual_frame=residual_frame
        )
        if wrapped.observation_space != probe.observation_space:
            raise ValueError(
                "the model's observation space differs from the robot environment's: set sim_env in the robot "
                f"configuration to the model's training environment.\nmodel: {probe.observation_space}\nrobot: "
                f"{wrapped.observation_space}"
            )
        del probe
        rows = read_rows(csv_path)
        recorder = BagRecorder(env.node, default_topics(cfg)) if s.record_bags else None

        def load_learner(path: str) -> Any:
            return IRRL.load(path, env=wrapped, device="cpu")

        pretrained = load_learner(s.model)
        learner = load_learner(ckpt_path) if os.path.exists(ckpt_path) else pretrained
        learned = int(getattr(learner, "online_learn_episodes", 0)) if learner is not pretrained else 0
        state["done"]["learn"] = learned
        # rows of episodes that neither the state nor the checkpoint accounts for were in progress at a crash:
        # they are dropped and redone
        done = {**state["done"], "learn": learned}
        rows = [row for row in rows if int(row["index"]) < done[row["phase"]]]
        write_rows(csv_path, rows)

        def bag_path(phase: str, index: int) -> str:
            return os.path.join(s.out_dir, "bags", f"{phase}_{index:03d}")

        def finish(row: dict[str, Any]) -> None:
            rows.append(row)
            write_rows(csv_path, rows)
            if on_episode is not None:
                on_episode(row)
            log(
                f"[{row['phase']} {row['index']}] {row['outcome']} steps={row['steps']} return={row['return']} "
                f"latency p99={row['latency_p99_ms']} ms"
            )

        def evaluate(phase: str, model: Any, n: int, seed_offset: int) -> None:
            index = state["done"][phase]
            attempt = 0
            while index < n:
                episode = EpisodeLog(env)
                bag = bag_path(phase, index) if recorder else ""
                obs, _ = wrapped.reset(seed=s.seed + seed_offset + index + 1000 * attempt)
                if recorder:
                    recorder.start(bag)
                while True:
                    action, _ = model.predict(obs, deterministic=True)
                    obs, reward, terminated, truncated, info = wrapped.step(action)
                    episode.add(float(reward), info)
                    if terminated or truncated:
                        break
                if recorder:
                    recorder.stop()
                row = episode.row(phase, index, int(model.num_timesteps), os.path.relpath(bag, s.out_dir) if bag else "")
                if str(row["counted"]) == "1":
                    finish(row)
                    index += 1
                    attempt = 0
                    state["done"][phase] = index
                    atomic_write(state_path, json.dumps(state, indent=2))
                else:  # an aborted episode (stale inputs) does not count: redo it
                    log(f"[{phase} {index}] {row['outcome']}: repeated")
                    attempt += 1

        warm_up(wrapped, pretrained)
        evaluate("before", pretrained, s.eval_episodes, 0)
        if learner is pretrained:  # learning starts from a copy: "before" keeps using the pre-trained weights
            learner = load_learner(s.model)
        while learned < s.learn_episodes:
            episode = EpisodeLog(env)
            bag = bag_path("learn", learned) if recorder else ""
            stopper = _StopAtEpisodeEnd(episode)
            learner._last_obs = None  # each episode starts with a reset of the robot
            learner.set_random_seed(s.seed + 5000 + learned)
            if recorder:
                recorder.start(bag)
            learner.learn(total_timesteps=2**62, callback=stopper.callback, reset_num_timesteps=False, log_interval=None)
            if recorder:
                recorder.stop()
            # the row first, then the checkpoint (the truth about what was learned), then the state
            finish(episode.row("learn", learned, int(learner.num_timesteps), os.path.relpath(bag, s.out_dir) if bag else ""))
            learned += 1
            learner.online_learn_episodes = learned
            save_model_atomically(learner, ckpt_path)
            state["done"]["learn"] = learned
            atomic_write(state_path, json.dumps(state, indent=2))
        evaluate("after", learner, eval_after, 10_000)
        state["finished"] = True
        atomic_write(state_path, json.dumps(state, indent=2))
    finally:
        env.close()
        if sim_process is not None and sim_process.poll() is None:
            sim_process.send_signal(signal.SIGTERM)
            sim_process.wait(timeout=10)

    metrics: dict[str, NavigationMetrics] = {}
    for phase, label in (("before", "Before"), ("after", "After")):
        records = [r for r in (record_from_row(row, env.time_step, env.v_pref) for row in rows if row["phase"] == phase) if r]
        if records:
            metrics[label] = summarize_episodes(records)
    table = format_table_ii(metrics, s.environment_label) if metrics else ""
    if table:
        atomic_write(os.path.join(s.out_dir, "table.md"), table)
        atomic_write(os.path.join(s.out_dir, "table.csv"), format_table_ii(metrics, s.environment_label, fmt="csv"))
    return {"table": table, "metrics": {k: v.as_dict() for k, v in metrics.items()}, "rows": rows, "settings": asdict(s)}


# ---------------------------------------------------------------------------------------------- command line
def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Add the ``online`` sub-command to an ``argparse`` sub-parser collection."""
    parser = subparsers.add_parser("online", help="evaluate, learn online with IRRL, evaluate again (the paper's Table II)")
    _add_arguments(parser)
    parser.set_defaults(func=_run_from_args)
    return parser


def _add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--model", required=True, help="pre-trained IRRL model (.zip)")
    parser.add_argument("--out", required=True, help="output directory (resumed when it holds a run)")
    parser.add_argument("--config", default=None, help="robot configuration (YAML/JSON); defaults if omitted")
    parser.add_argument("--eval-episodes", type=int, default=50, help="evaluation episodes before learning")
    parser.add_argument("--learn-episodes", type=int, default=100, help="online learning episodes")
    parser.add_argument("--eval-after", type=int, default=None, help="evaluation episodes after (default: --eval-episodes)")
    parser.add_argument(
        "--base-policy", default="sfm", help="base controller of the residual (sfm, orca, linear, module:Class)"
    )
    parser.add_argument("--label", default="virtual pedestrians", help="environment label of the table")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--no-bags", action="store_true", help="do not record rosbag2 bags")
    parser.add_argument("--sim-robot", action="store_true", help="also start the simulated robot (no hardware)")
    parser.add_argument("--fresh", action="store_true", help="refuse to resume an existing run in --out")
    parser.add_argument("--quiet", action="store_true")
    parser.add_argument(
        "--ros-args",
        dest="ros_args",
        nargs=argparse.REMAINDER,
        default=None,
        help="ROS arguments of the nodes to the end of the line: -r __ns:=/robot1, -r from:=to, -p name:=value",
    )


def _run_from_args(args: argparse.Namespace) -> int:
    from sb3_irrl.experiments.options import check_input_file, check_output_folder

    check_input_file(args.model, "--model")
    if args.config is not None:
        check_input_file(args.config, "--config")
    check_output_folder(args.out, "--out")
    settings = OnlineSettings(
        model=args.model,
        out_dir=args.out,
        config=args.config,
        eval_episodes=args.eval_episodes,
        learn_episodes=args.learn_episodes,
        eval_after=args.eval_after,
        base_policy=args.base_policy,
        record_bags=not args.no_bags,
        environment_label=args.label,
        seed=args.seed,
        sim_robot=args.sim_robot,
        fresh=args.fresh,
        verbose=not args.quiet,
        ros_args=["--ros-args", *args.ros_args] if args.ros_args is not None else [],
    )
    result = run_online(settings)
    if result["table"]:
        print(result["table"], end="")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m sb3_irrl.experiments.online ...``"""
    parser = argparse.ArgumentParser(prog="python -m sb3_irrl.experiments.online", description=__doc__.split("\n\n")[0])
    _add_arguments(parser)
    return _run_from_args(parser.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
