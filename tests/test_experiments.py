"""sb3_irrl.experiments and ``sb3-irrl train / evaluate / benchmark / plot``: real processes, tiny budgets."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import torch as th

from sb3_irrl.cli import main
from sb3_irrl.experiments.grid import grid_specs, run_grid
from sb3_irrl.experiments.methods import METHODS
from sb3_irrl.experiments.report import PAPER_TABLE_I, load_runs
from sb3_irrl.experiments.run_files import jsonable, load_buffer, save_buffer
from sb3_irrl.experiments.runner import RunSpec, run_experiment, run_status

th.set_num_threads(1)

CLI = [sys.executable, "-m", "sb3_irrl.cli"]
# Keys of every learner's run.json (the file format a resumed run must keep too).
RUN_KEYS = {"format", "method", "label", "human_policy", "seed", "config", "episodes", "steps", "curve", "final"}
RUN_KEYS |= {"final_episodes", "model", "best", "timing"}
QUICK_METHODS = ["sfm", "irrl", "irrl_no_residual", "sac1"]
QUICK = ["--quick", "--methods", *QUICK_METHODS, "--human-policy", "sfm", "orca", "--seeds", "0", "1"]
QUICK += ["--episodes", "4", "--eval-every", "2", "--eval-episodes", "3", "--final-episodes", "6", "--jobs", "2"]
FIGURES = ["learning_curves", "incremental_methods", "residual_ablation", "trajectories_sfm", "trajectories_orca"]


def _env() -> dict[str, str]:
    return {**os.environ, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}


def _cli(*args: str, timeout: float = 300) -> subprocess.CompletedProcess[str]:
    return subprocess.run([*CLI, *args], capture_output=True, text=True, timeout=timeout, env=_env(), check=False)


def _base_metrics(human_policy: str, n: int, phase: str = "test") -> dict[str, float]:
    from sb3_irrl.controllers import SocialForcePolicy
    from sb3_irrl.envs import CrowdNavEnv
    from sb3_irrl.evaluation import evaluate_navigation

    env = CrowdNavEnv(human_policy=human_policy, robot_visible=True)  # type: ignore[arg-type]
    return evaluate_navigation(SocialForcePolicy(), env, n_episodes=n, phase=phase).as_dict()


def _same(record_metrics: dict[str, Any], expected: dict[str, float]) -> None:
    for key, value in expected.items():
        got = record_metrics[key]
        if np.isnan(value):
            assert got is None, key
        else:
            assert got == value, key  # exactly: the same controller on the same cases


# ----------------------------------------------------------------------------------------------------- fast checks
def test_grid_specs_order_and_validation(tmp_path: Path) -> None:
    specs = grid_specs(["irrl", "sfm"], ["sfm", "orca"], [3, 1], episodes=5, out=str(tmp_path))
    assert [(s.human_policy, s.method, s.seed) for s in specs] == [
        ("sfm", "sfm", 3),
        ("sfm", "irrl", 3),
        ("sfm", "irrl", 1),
        ("orca", "sfm", 3),
        ("orca", "irrl", 3),
        ("orca", "irrl", 1),
    ]  # table order, the deterministic base once per pedestrian model
    assert specs[1].run_dir == os.path.join(str(tmp_path), "runs", "sfm", "irrl", "seed3")
    assert all(run_status(s) == "new" for s in specs)
    with pytest.raises(ValueError, match="unknown method"):
        grid_specs(["dqn"], ["sfm"], [0])
    with pytest.raises(ValueError, match="unknown human_policy"):
        RunSpec(method="irrl", human_policy="crowd")
    with pytest.raises(ValueError, match="called 'human_policy'"):
        RunSpec(method="irrl", pedestrians="sfm")
    with pytest.raises(ValueError, match="episodes must be a positive integer"):
        RunSpec(method="irrl", episodes=0)
    with pytest.raises(ValueError, match="1000 cases"):
        RunSpec(method="irrl", final_episodes=1001)
    with pytest.raises(ValueError, match="distinct"):
        grid_specs(["irrl"], ["sfm"], [0, 0])
    with pytest.raises(ValueError, match="backend"):
        run_grid(specs, backend="slurm")
    # the budget decides what may be reused; output options do not
    a = RunSpec(method="irrl", episodes=5, out="x", tensorboard=True)
    assert a.budget() == RunSpec(method="irrl", episodes=5, out="y").budget()
    assert a.budget() != RunSpec(method="irrl", episodes=6).budget()
    assert RunSpec.from_dict(a.to_dict()) == a
    assert set(PAPER_TABLE_I) == {m for m in METHODS if m != "irrl_no_residual"}


def test_replay_buffer_checkpoint_keeps_the_filled_part(tmp_path: Path) -> None:
    from gymnasium import spaces
    from stable_baselines3.common.buffers import DictReplayBuffer

    obs_space = spaces.Dict({"a": spaces.Box(-1, 1, (3,)), "b": spaces.Box(-1, 1, (2, 2))})
    buffer = DictReplayBuffer(100, obs_space, spaces.Box(-1, 1, (2,)), device="cpu")
    rng = np.random.default_rng(0)
    for _ in range(7):
        obs = {k: rng.normal(size=(1, *s.shape)).astype(np.float32) for k, s in obs_space.spaces.items()}
        nxt = {k: rng.normal(size=(1, *s.shape)).astype(np.float32) for k, s in obs_space.spaces.items()}
        buffer.add(obs, nxt, rng.normal(size=(1, 2)), rng.normal(size=1), np.array([False]), [{}])
    path = str(tmp_path / "buffer.npz")
    save_buffer(buffer, path)
    assert os.path.getsize(path) < 10_000  # the 7 filled rows, not the 100 allocated
    restored = DictReplayBuffer(100, obs_space, spaces.Box(-1, 1, (2,)), device="cpu")
    load_buffer(restored, path)
    assert restored.pos == 7 and not restored.full
    for key in obs_space.spaces:
        np.testing.assert_array_equal(restored.observations[key], buffer.observations[key])
        np.testing.assert_array_equal(restored.next_observations[key], buffer.next_observations[key])
    np.testing.assert_array_equal(restored.actions, buffer.actions)
    np.testing.assert_array_equal(restored.rewards, buffer.rewards)


def test_learning_rate_schedules_follow_the_episode_budget(tmp_path: Path) -> None:
    # rl-zoo3's "lin_<v>" decays over the EPISODE budget: SB3 would compute the progress from a step budget
    # (10**15 here), overwriting any callback's value before train() reads it.
    from sb3_irrl import IRRL
    from sb3_irrl.zoo import config_path

    text = config_path("irrl").read_text().replace("learning_rate: !!float 1e-3", "learning_rate: lin_1e-3", 2)
    assert "lin_1e-3" in text
    config = tmp_path / "irrl.yml"
    config.write_text(text)
    spec = RunSpec(method="irrl", episodes=4, eval_every=4, eval_episodes=1, final_episodes=1, config=str(config))
    spec.out = str(tmp_path)
    record = run_experiment(spec, log=lambda line: None)
    model = IRRL.load(os.path.join(spec.run_dir, "model.zip"), device="cpu")
    # the last update happened during episode 4: 3 of 4 episodes done -> progress remaining 0.25
    assert model.critic.optimizer.param_groups[0]["lr"] == pytest.approx(0.25e-3, rel=1e-9)
    # IRRL's default actor rate (2e-4 decaying linearly to 0, a schedule object) follows the same budget
    assert model.actor.optimizer.param_groups[0]["lr"] == pytest.approx(0.25 * 2e-4, rel=1e-9)
    assert record["config"]["algo_kwargs"]["learning_rate"].startswith("LinearSchedule")


def test_hyperparams_given_on_the_command_line_read_schedules_as_the_zoo_files() -> None:
    # `sb3-irrl train --hyperparams '{"actor_learning_rate": "lin_2e-4"}'` is the zoo file's "lin_<v>", not a string
    from sb3_irrl.experiments.methods import build_envs, build_model

    method = METHODS["irrl"]

    def build(actor_learning_rate: str) -> Any:
        overrides = {"actor_learning_rate": actor_learning_rate}
        return build_model(method, build_envs(method, "sfm"), human_policy="sfm", seed=0, overrides=overrides)

    model = build("lin_2e-4")
    assert model.actor_lr_schedule(1.0) == pytest.approx(2e-4) and model.actor_lr_schedule(0.25) == pytest.approx(5e-5)
    with pytest.raises(ValueError, match="actor_learning_rate: schedule string must look like 'lin_1e-3'"):
        build("2e-4")


# ------------------------------------------------------------------------------------------------ the quick grid
@pytest.fixture(scope="module")
def quick_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("quick")
    result = _cli("benchmark", *QUICK, "--out", str(out), "--no-progress-bar")
    assert result.returncode == 0, result.stdout + result.stderr
    assert "14 runs finished, 0 skipped" in result.stderr
    return out


@pytest.mark.slow
def test_benchmark_quick_writes_every_table_and_figure(quick_dir: Path) -> None:
    for name in ("table.md", "table.csv", "table.json"):
        assert (quick_dir / name).stat().st_size > 200, name
    for name in FIGURES:
        path = quick_dir / "figures" / f"{name}.png"
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name
        assert path.stat().st_size > 20_000, name
    markdown = (quick_dir / "table.md").read_text()
    assert "Budget: 4 training episodes per run, seeds 0/1" in markdown
    for method in QUICK_METHODS:
        assert f"| {METHODS[method].label} |" in markdown
    assert "## Paper (Table I" in markdown and "0.988 ± 0.003" in markdown
    csv_lines = (quick_dir / "table.csv").read_text().splitlines()
    assert len(csv_lines) == 1 + 2 * len(QUICK_METHODS)

    table = json.loads((quick_dir / "table.json").read_text())
    assert table["budget"]["seeds"] == [0, 1] and table["budget"]["training_episodes"] == [4]
    for row in table["rows"]:
        mean = row["mean"]
        assert row["n_runs"] == (1 if row["label"] == METHODS["sfm"].label else 2)
        assert mean["success_rate"] + mean["collision_rate"] + mean["timeout_rate"] == pytest.approx(1.0)
        assert all(0.0 <= mean[k] <= 1.0 for k in ("success_rate", "collision_rate", "timeout_rate"))
        assert -0.3 <= mean["return"] <= 1.0

    records = load_runs(str(quick_dir))
    assert len(records) == 14
    for crowd in ("sfm", "orca"):
        base = next(r for r in records if r["method"] == "sfm" and r["human_policy"] == crowd)
        _same(base["final"], _base_metrics(crowd, 6))  # the sfm row is the base controller on the same cases
        _same(base["curve_reference"], _base_metrics(crowd, 3))
        for record in records:
            if record["method"] == "sfm" or record["human_policy"] != crowd:
                continue
            assert set(record) - {"_dir"} == RUN_KEYS
            assert record["episodes"] == 4 and record["steps"] > 4
            assert [e["episodes"] for e in record["curve"]] == [0, 2, 4]
            assert record["final"]["n_episodes"] == 6 and len(record["final_episodes"]) == 6
            assert os.path.isfile(os.path.join(record["_dir"], "model.zip"))
            assert not os.path.exists(os.path.join(record["_dir"], "checkpoint.json"))
            if METHODS[record["method"]].residual:  # a zero residual at the start: exactly the base controller
                start = {k: v for k, v in record["curve"][0].items() if k in base["curve_reference"]}
                assert start == base["curve_reference"], record["_dir"]


@pytest.mark.slow
def test_rerun_skips_finished_runs(quick_dir: Path) -> None:
    paths = sorted(quick_dir.glob("runs/*/*/seed*/run.json"))
    mtimes = [p.stat().st_mtime_ns for p in paths]
    start = time.perf_counter()
    result = _cli("benchmark", *QUICK, "--out", str(quick_dir), "--no-progress-bar", "--no-plots")
    elapsed = time.perf_counter() - start
    assert result.returncode == 0, result.stderr
    assert "0 runs finished, 14 skipped" in result.stderr
    assert [p.stat().st_mtime_ns for p in paths] == mtimes
    assert elapsed < 60  # no training: interpreter start, torch import, the tables
    # another budget in the same folder is refused before anything runs
    other = _cli("benchmark", *QUICK[:-6], "--episodes", "5", "--out", str(quick_dir), "--no-plots")
    assert other.returncode == 2 and "other settings" in other.stderr


@pytest.mark.slow
def test_evaluate_and_plot_commands(quick_dir: Path, capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    model = quick_dir / "runs" / "orca" / "irrl" / "seed1" / "model.zip"
    record = json.loads((model.parent / "run.json").read_text())
    assert main(["evaluate", str(model), "--episodes", "6", "--json", str(tmp_path / "m.json")]) == 0
    assert "| IRRL (w/o buffer) |" in capsys.readouterr().out
    (evaluated,) = json.loads((tmp_path / "m.json").read_text())
    assert evaluated["human_policy"] == "orca"  # read from run.json
    _same(record["final"], {k: v for k, v in evaluated.items() if k in record["final"]})

    assert main(["evaluate", "--method", "sfm", "--human-policy", "sfm", "--episodes", "4", "--format", "csv"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[1].startswith("SFM (base policy),SFM pedestrians,1,4,")
    with pytest.raises(SystemExit):
        main(["evaluate", "--method", "irrl"])  # a learner needs its model
    assert "needs a MODEL.zip" in capsys.readouterr().err

    figures = tmp_path / "figures"
    assert main(["plot", str(quick_dir), "--out", str(figures), "--no-trajectories"]) == 0
    assert sorted(p.stem for p in figures.glob("*.png")) == sorted(FIGURES[:3])
    with pytest.raises(SystemExit):
        main(["plot", str(tmp_path / "nothing")])


def test_train_prints_the_table_against_the_base_and_writes_the_figures(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """The README's main job: one short IRRL run ends with the SFM base row beside it and the figures."""
    args = ["train", "--method", "irrl", "--human-policy", "sfm", "--episodes", "4", "--eval-every", "2"]
    args += ["--eval-episodes", "3", "--final-episodes", "6", "--out", str(tmp_path), "--quiet"]
    assert main(args) == 0
    out = capsys.readouterr().out
    base_row = next(line for line in out.splitlines() if line.startswith("| SFM (base policy) |"))
    assert "| IRRL (w/o buffer) |" in out
    base = _base_metrics("sfm", 6)
    assert f"{base['success_rate']:.3f} ± 0.000" in base_row  # the base on the same 6 final cases
    figures = tmp_path / "runs" / "sfm" / "irrl" / "seed0" / "figures"
    assert {"learning_curves", "trajectories_sfm"} <= {p.stem for p in figures.glob("*.png")}
    assert all(p.stat().st_size > 10_000 for p in figures.glob("*.png"))


class _SpecSeen(Exception):
    """Raised by the stand-in runner below once it has seen the runs' specs (nothing is trained)."""


@pytest.mark.parametrize(
    "method, human_policy, extra, episodes",
    [
        ("irrl", "orca", [], 600),  # the zoo entries' budget (zoo_configs/irrl.yml: 3e4 steps, about 600 episodes)
        ("irrl", "sfm", [], 600),
        ("sac", "orca", [], 1000),  # the other methods keep the benchmark's budget
        ("irrl", "orca", ["--episodes", "40"], 40),  # given: as given
        ("irrl", "orca", ["--seeds", "0-2"], 600),  # several seeds in one BatchedIRRL
        ("irrl", "sfm", ["--seeds", "0,1", "--no-batch"], 600),
        ("irrl", "orca", ["--config", "CONFIG"], 1000),  # another file's entries: its budget is unknown
    ],
)
def test_train_defaults_to_the_budget_of_the_packaged_zoo_entry(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, method: str, human_policy: str, extra: list[str], episodes: int
) -> None:
    from sb3_irrl.experiments import runner

    seen: list[RunSpec] = []

    def record_specs(specs: Any, force: bool = False) -> Any:
        seen.extend(specs if isinstance(specs, list) else [specs])
        raise _SpecSeen

    monkeypatch.setattr(runner, "run_experiment", record_specs)
    monkeypatch.setattr(runner, "run_seed_batch", record_specs)
    config = tmp_path / "irrl.yml"
    config.write_text((Path(__file__).parents[1] / "zoo_configs" / "irrl.yml").read_text())
    extra = [str(config) if item == "CONFIG" else item for item in extra]
    with pytest.raises(_SpecSeen):
        main(["train", "--method", method, "--human-policy", human_policy, "--out", str(tmp_path / "out"), *extra])
    assert seen and {spec.episodes for spec in seen} == {episodes}


@pytest.mark.parametrize(
    "extra, episodes",
    [
        ([], {("irrl", "orca"): 600, ("irrl", "sfm"): 600, ("sac", "orca"): 1000, ("sac", "sfm"): 1000}),
        (["--episodes", "40"], {("irrl", "orca"): 40, ("irrl", "sfm"): 40, ("sac", "orca"): 40, ("sac", "sfm"): 40}),
        (["--config", "CONFIG"], {("irrl", "orca"): 1000, ("irrl", "sfm"): 1000, ("sac", "orca"): 1000, ("sac", "sfm"): 1000}),
    ],
)
def test_benchmark_trains_irrl_for_the_budget_of_its_zoo_entries(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, extra: list[str], episodes: dict[tuple[str, str], int]
) -> None:
    """``benchmark`` without ``--episodes``: IRRL's packaged entries at the budget they were measured at (as ``train``),
    the other methods at the benchmark's; ``--episodes`` or another zoo file give every run the same budget."""
    from sb3_irrl.experiments import grid

    seen: list[RunSpec] = []

    def record_specs(specs: Any, **kwargs: Any) -> Any:
        seen.extend(specs)
        raise _SpecSeen

    monkeypatch.setattr(grid, "run_grid", record_specs)
    config_dir = tmp_path / "configs"
    config_dir.mkdir()
    for algo in ("irrl", "sac"):
        (config_dir / f"{algo}.yml").write_text((Path(__file__).parents[1] / "zoo_configs" / f"{algo}.yml").read_text())
    extra = [str(config_dir / "irrl.yml") if item == "CONFIG" else item for item in extra]
    args = ["benchmark", "--methods", "irrl", "sac", "--human-policy", "orca", "sfm", "--out", str(tmp_path / "out")]
    with pytest.raises(_SpecSeen):
        main([*args, *extra])
    assert {(spec.method, spec.human_policy): spec.episodes for spec in seen} == episodes
    assert len(seen) == 4 * 3  # three seeds each


def test_select_best_keeps_the_model_of_the_best_validation_point(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """``train --select-best``: best_model.zip is the model of the curve point with the best validation
    (success rate, then return), the first of equals, and the record names that point."""
    from sb3_irrl import IRRL
    from sb3_irrl.experiments import trainer

    states: list[dict[str, th.Tensor]] = []
    evaluate_point = trainer.Trainer.evaluate_point

    def evaluate_and_record(self: Any) -> None:
        evaluate_point(self)
        states.append({k: v.clone() for k, v in self.model.policy.state_dict().items()})

    monkeypatch.setattr(trainer.Trainer, "evaluate_point", evaluate_and_record)
    args = ["train", "--method", "irrl", "--human-policy", "sfm", "--episodes", "8", "--eval-every", "2"]
    args += ["--eval-episodes", "1", "--val-episodes", "3", "--final-episodes", "1", "--select-best", "--quiet"]
    # a fast weight average, so that a few episodes move the deployed (averaged) actor and the validation scores
    args += ["--hyperparams", '{"actor_averaging": 0.05}', "--no-plots", "--out", str(tmp_path)]
    assert main(args) == 0
    run_dir = tmp_path / "runs" / "sfm" / "irrl" / "seed0"
    record = json.loads((run_dir / "run.json").read_text())
    curve = record["curve"]
    assert len(curve) == len(states) == 5
    keys = [(point["val"]["success_rate"], point["val"]["return"]) for point in curve]
    best = keys.index(max(keys))
    # the scores differ (a reversed comparison picks another point) and so do the models (a wrong one is seen)
    assert keys.index(min(keys)) != best
    assert all(any(not th.equal(states[i][k], states[best][k]) for k in states[best]) for i in range(len(states)) if i != best)
    assert record["best"]["episodes"] == curve[best]["episodes"] and record["best"]["steps"] == curve[best]["steps"]
    assert record["best"]["val"] == curve[best]["val"]
    saved = IRRL.load(run_dir / "best_model.zip", device="cpu").policy.state_dict()
    assert saved.keys() == states[best].keys()
    for key, value in states[best].items():
        assert th.equal(saved[key], value), key


# -------------------------------------------------------------------------------------------------------- resume
@pytest.mark.slow
def test_killed_run_resumes_from_its_checkpoint(tmp_path: Path) -> None:
    budget = ["--episodes", "40", "--eval-every", "5", "--eval-episodes", "2", "--final-episodes", "3"]
    run_dir = tmp_path / "runs" / "sfm" / "irrl" / "seed0"
    process = subprocess.Popen(
        [*CLI, "train", "--method", "irrl", *budget, "--out", str(tmp_path), "--quiet"],
        env=_env(),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    state: dict[str, Any] = {}
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and process.poll() is None:
            pointer = run_dir / "checkpoint.json"
            if pointer.exists():
                try:
                    state = json.loads((run_dir / json.loads(pointer.read_text())["dir"] / "state.json").read_text())
                except (OSError, ValueError, KeyError):
                    state = {}
                if state.get("episodes", 0) >= 5:
                    break
            time.sleep(0.1)
        process.send_signal(signal.SIGKILL)
    finally:
        process.wait(timeout=30)
    assert 5 <= state["episodes"] < 40, "the run must be killed after its first training checkpoint"
    assert not (run_dir / "run.json").exists()
    assert (
        run_status(RunSpec(method="irrl", episodes=40, eval_every=5, eval_episodes=2, final_episodes=3, out=str(tmp_path)))
        == "resume"
    )

    # the benchmark resumes it (same settings, same folder)
    result = _cli(
        "benchmark",
        "--methods",
        "irrl",
        "--human-policy",
        "sfm",
        "--seeds",
        "0",
        *budget,
        "--out",
        str(tmp_path),
        "--no-plots",
        "--jobs",
        "1",
    )
    assert result.returncode == 0, result.stderr
    assert "1 to resume" in result.stderr
    record = json.loads((run_dir / "run.json").read_text())
    assert set(record) == RUN_KEYS
    assert record["episodes"] == 40 and record["timing"]["resumes"] == 1
    assert [e["episodes"] for e in record["curve"]] == list(range(0, 41, 5))
    steps = [e["steps"] for e in record["curve"]]
    assert steps == sorted(steps) and steps[-1] == record["steps"]
    assert (run_dir / "model.zip").exists() and not (run_dir / "checkpoint.json").exists()
    assert not list(run_dir.glob("ckpt-*"))


def _random_state(model: Any) -> tuple[Any, ...]:
    """The global generators' states and the model's action-space generator's state."""
    import random

    return th.get_rng_state(), np.random.get_state(), random.getstate(), model.action_space.np_random.bit_generator.state


def _assert_same_random_state(first: tuple[Any, ...], second: tuple[Any, ...]) -> None:
    assert th.equal(first[0], second[0]), "torch"
    assert first[1][0] == second[1][0] and first[1][2:] == second[1][2:], "numpy"
    np.testing.assert_array_equal(first[1][1], second[1][1], err_msg="numpy")
    assert first[2] == second[2], "random"
    assert first[3] == second[3], "action space"


def test_resumed_learner_equals_the_checkpointed_one(tmp_path: Path) -> None:
    """A run stopped after a checkpoint resumes with the checkpointed learner: every weight, Adam moment,
    temperature, input and TD statistic, counter, the run's own records and every random generator's state."""
    import random

    from conftest import assert_same_state, learner_state

    from sb3_irrl.experiments import trainer
    from sb3_irrl.experiments.methods import hyperparams

    class Stopped(Exception):
        pass

    spec = RunSpec(method="irrl", episodes=8, eval_every=2, eval_episodes=1, final_episodes=1, out=str(tmp_path))
    hp = hyperparams(spec.method_info, spec.human_policy, spec.config)
    first = trainer.Trainer(spec, lambda line: None, hp)
    first.build()
    checkpointed: dict[str, Any] = {}
    checkpoint = first.checkpoint

    def checkpoint_then_stop() -> None:
        checkpoint()
        if first.episodes >= 4:  # a kill right after the second training checkpoint
            checkpointed["learner"] = learner_state(first.model)
            checkpointed["run"] = {k: v for k, v in first._state().items() if k not in ("time", "timing")}
            checkpointed["random"] = _random_state(first.model)
            raise Stopped

    first.checkpoint = checkpoint_then_stop  # type: ignore[method-assign]
    with pytest.raises(Stopped):
        first.train()
    assert checkpointed["learner"]["num_timesteps"] > 0 and checkpointed["learner"]["_n_updates"] > 0

    rng_states = []
    for _ in range(2):
        resumed = trainer.Trainer(spec, lambda line: None, hp)
        resumed.build()
        assert_same_state(learner_state(resumed.model), checkpointed["learner"])
        run_state = {k: v for k, v in resumed._state().items() if k not in ("time", "timing", "resumes")}
        assert run_state == {k: v for k, v in checkpointed["run"].items() if k != "resumes"}
        assert resumed.resumes == checkpointed["run"]["resumes"] + 1
        _assert_same_random_state(_random_state(resumed.model), checkpointed["random"])
        rng_states.append(
            (th.get_rng_state(), np.random.get_state()[1].copy(), random.getstate(), resumed.model.action_space.sample())
        )
    # two resumes from one checkpoint draw the same random numbers
    assert th.equal(rng_states[0][0], rng_states[1][0])
    np.testing.assert_array_equal(rng_states[0][1], rng_states[1][1])
    assert rng_states[0][2] == rng_states[1][2]
    np.testing.assert_array_equal(rng_states[0][3], rng_states[1][3])
    # and the resumed run finishes the budget from there
    resumed.train()
    assert resumed.episodes == 8 and [point["episodes"] for point in resumed.curve] == [0, 2, 4, 6, 8]


@pytest.mark.parametrize("method", ["irrl", "sac1", "td3_1", "stream_ac", "sac"])
def test_killed_and_resumed_run_equals_the_uninterrupted_one(tmp_path: Path, method: str) -> None:
    """Stopped right after a checkpoint and resumed, a run ends bit for bit where the uninterrupted run ends: the
    same learner state, random generators, environment generator and curve."""
    from conftest import assert_same_state, learner_state

    from sb3_irrl.experiments import trainer
    from sb3_irrl.experiments.methods import hyperparams
    from sb3_irrl.experiments.random_state import ResetRecorder

    class Stopped(Exception):
        pass

    overrides = {"learning_starts": 10} if method == "sac" else {}  # the stock buffer's sampling within the budget
    hp = hyperparams(METHODS[method], "sfm", None)

    def make(folder: str) -> trainer.Trainer:
        budget = {"episodes": 4, "eval_every": 2, "eval_episodes": 1, "final_episodes": 1}
        spec = RunSpec(method, **budget, hyperparams=overrides, out=str(tmp_path / folder))  # type: ignore[arg-type]
        run = trainer.Trainer(spec, lambda line: None, hp)
        run.build()
        return run

    def end_state(run: trainer.Trainer) -> dict[str, Any]:
        recorder = run.model.env.envs[0].env
        assert isinstance(recorder, ResetRecorder)
        return {
            "learner": learner_state(run.model),
            "random": _random_state(run.model),
            "env": recorder.unwrapped.np_random.bit_generator.state,
            "curve": [{k: v for k, v in jsonable(point).items() if k != "train_s"} for point in run.curve],  # NaN: None
        }

    whole = make("whole")
    whole.train()
    expected = end_state(whole)

    killed = make("killed")
    checkpoint = killed.checkpoint

    def checkpoint_then_stop() -> None:
        checkpoint()
        if killed.episodes == 2:
            raise Stopped

    killed.checkpoint = checkpoint_then_stop  # type: ignore[method-assign]
    with pytest.raises(Stopped):
        killed.train()
    stopped_at = killed.model.num_timesteps
    resumed = make("killed")
    assert resumed.resumes == 1 and resumed.episodes == 2 and 0 < resumed.model.num_timesteps == stopped_at
    resumed.train()
    got = end_state(resumed)
    assert got["learner"]["num_timesteps"] == expected["learner"]["num_timesteps"] > stopped_at
    assert_same_state(got["learner"], expected["learner"])
    _assert_same_random_state(got["random"], expected["random"])
    assert got["env"] == expected["env"]
    assert got["curve"] == expected["curve"]


@pytest.mark.slow
def test_every_learner_starts_at_the_base_and_a_finished_run_is_reused(tmp_path: Path) -> None:
    base = _base_metrics("sfm", 2)
    for method in ("sac", "td3", "ppo", "stream_ac", "td3_1"):
        spec = RunSpec(method=method, episodes=2, eval_every=1, eval_episodes=2, final_episodes=2, out=str(tmp_path))
        record = run_experiment(spec, log=lambda line: None)
        assert record["episodes"] == 2 and [e["episodes"] for e in record["curve"]] == [0, 1, 2], method
        _same({k: v for k, v in record["curve"][0].items() if k in base}, base)  # zero residual at the start
    # a finished run is returned as it is, without running again
    mtime = os.path.getmtime(os.path.join(spec.run_dir, "run.json"))
    assert run_experiment(spec, log=lambda line: None)["episodes"] == 2
    assert os.path.getmtime(os.path.join(spec.run_dir, "run.json")) == mtime


# ------------------------------------------------------------------------------------------------------------ Ray
@pytest.mark.slow
def test_ray_backend_runs_the_grid_on_a_local_instance(tmp_path: Path) -> None:
    specs = grid_specs(
        ["sfm", "irrl"], ["sfm"], [0, 1], episodes=3, eval_every=3, eval_episodes=2, final_episodes=3, out=str(tmp_path)
    )
    sigint_before = signal.getsignal(signal.SIGINT)
    result = run_grid(specs, jobs=2, backend="ray", progress_bar=False, log=lambda line: None)
    assert signal.getsignal(signal.SIGINT) is sigint_before  # ray.init's handlers are gone again
    assert result.ok, result.failed
    assert len(result.finished) == 3
    records = load_runs(str(tmp_path))
    assert [(r["method"], r["seed"], r.get("episodes")) for r in records] == [("sfm", 0, None), ("irrl", 0, 3), ("irrl", 1, 3)]
    assert all(os.path.getsize(os.path.join(r["_dir"], "log.txt")) > 0 for r in records)  # the task's output
    again = run_grid(specs, jobs=2, backend="ray", progress_bar=False, log=lambda line: None)
    assert len(again.skipped) == 3 and not again.finished  # skipped before Ray is even started
