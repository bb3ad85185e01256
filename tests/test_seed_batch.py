"""IRRL runs batched over seeds through the experiment runner write the files of separate runs."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import torch as th

from sb3_irrl import IRRL
from sb3_irrl.cli import main
from sb3_irrl.experiments import trainer as trainer_module
from sb3_irrl.experiments.runner import RunSpec, run_experiment, run_seed_batch, run_status

th.set_num_threads(1)

# the keys of a curve point and of the timing that are wall times (they differ between any two runs)
WALL_TIMES = {"train_s"}
TIMING_KEYS = {"train_s", "eval_s", "checkpoint_s", "final_eval_s", "total_s", "steps_per_s", "resumes"}
TIMING_KEYS |= {"wall_s_last_session"}


def _specs(out: Path, seeds: list[int], **budget: Any) -> list[RunSpec]:
    settings = {"episodes": 3, "eval_every": 2, "eval_episodes": 2, "final_episodes": 2, **budget}
    return [RunSpec(method="irrl", seed=seed, out=str(out), verbose=0, **settings) for seed in seeds]


def _without_wall_times(record: dict[str, Any]) -> dict[str, Any]:
    record = {key: value for key, value in record.items() if key not in ("timing", "config")}
    record["curve"] = [{k: v for k, v in point.items() if k not in WALL_TIMES} for point in record["curve"]]
    return record


def _max_gap(first: str, second: str) -> float:
    a, b = IRRL.load(first, device="cpu"), IRRL.load(second, device="cpu")
    return max(float((p - q).detach().abs().max()) for p, q in zip(a.policy.parameters(), b.policy.parameters(), strict=True))


def _files(run_dir: str) -> set[str]:
    return {os.path.relpath(os.path.join(root, name), run_dir) for root, _, names in os.walk(run_dir) for name in names}


def test_batched_seeds_write_the_files_of_separate_runs_in_float64(tmp_path: Path, float64: None) -> None:
    seeds = [0, 1, 2]
    separate_specs = _specs(tmp_path / "separate", seeds)
    separate = [run_experiment(spec, log=lambda line: None) for spec in separate_specs]
    specs = _specs(tmp_path / "batched", seeds)
    batched = run_seed_batch(specs, log=lambda line: None)
    assert [record["seed"] for record in batched] == seeds
    for alone, together, spec, alone_spec in zip(separate, batched, specs, separate_specs, strict=True):
        # the same files, the same record format (the batched one says it was batched) and the same content
        assert _files(spec.run_dir) == _files(alone_spec.run_dir)
        assert set(together) == set(alone)
        assert set(together["timing"]) == TIMING_KEYS | {"batched_seeds"} and together["timing"]["batched_seeds"] == 3
        assert together["config"] == alone["config"]
        assert _without_wall_times(together) == _without_wall_times(alone)
        assert together["episodes"] == 3 and [point["episodes"] for point in together["curve"]] == [0, 2, 3]
        assert _max_gap(os.path.join(spec.run_dir, "model.zip"), os.path.join(alone_spec.run_dir, "model.zip")) <= 1e-9
    # the seeds are different runs: their own episodes and weights
    assert batched[0]["steps"] != batched[1]["steps"] or batched[0]["curve"] != batched[1]["curve"]
    first = os.path.join(specs[0].run_dir, "model.zip")
    assert _max_gap(first, os.path.join(specs[1].run_dir, "model.zip")) > 1e-3


def test_a_seed_batch_killed_midway_resumes_every_seed_from_its_own_checkpoint(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    class Killed(Exception):
        pass

    specs = _specs(tmp_path, [0, 1, 2], episodes=6, eval_every=2)
    episode_end = trainer_module.Trainer.on_episode_end
    ended: list[int] = []

    def end_then_die(self: trainer_module.Trainer, info: Any) -> None:
        episode_end(self, info)
        ended.append(self.spec.seed)
        if len(ended) == 10:  # 10 of the 18 episodes: every seed has passed a checkpoint, none has finished
            raise Killed

    monkeypatch.setattr(trainer_module.Trainer, "on_episode_end", end_then_die)
    with pytest.raises(Killed):
        run_seed_batch(specs, log=lambda line: None)
    monkeypatch.undo()
    checkpoints = []
    for spec in specs:
        assert run_status(spec) == "resume"
        pointer = json.loads(Path(spec.run_dir, "checkpoint.json").read_text())
        checkpoints.append(json.loads(Path(spec.run_dir, pointer["dir"], "state.json").read_text()))
    assert all(2 <= state["episodes"] < 6 for state in checkpoints)
    # the seeds end their episodes at different steps: checkpoints at different step counts, resumed in one batch
    assert len({state["steps"] for state in checkpoints}) > 1

    records = run_seed_batch(specs, log=lambda line: None)
    for record, state in zip(records, checkpoints, strict=True):
        assert record["episodes"] == 6 and record["timing"]["resumes"] == 1
        assert [point["episodes"] for point in record["curve"]] == [0, 2, 4, 6]
        assert record["curve"][: len(state["curve"])] == state["curve"]  # the checkpointed points are kept
        steps = [point["steps"] for point in record["curve"]]
        assert steps == sorted(steps) and steps[-1] == record["steps"] > state["steps"]
    for spec in specs:
        assert run_status(spec) == "done" and not list(Path(spec.run_dir).glob("ckpt-*"))
        model = IRRL.load(os.path.join(spec.run_dir, "model.zip"), device="cpu")
        assert all(np.isfinite(p.detach().numpy()).all() for p in model.policy.parameters())
    # finished runs are not run again
    assert [r["steps"] for r in run_seed_batch(specs, log=lambda line: None)] == [r["steps"] for r in records]


def test_learning_rates_follow_each_seeds_own_episode_budget(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    specs = _specs(tmp_path, [0, 1], episodes=4, eval_every=4, eval_episodes=1, final_episodes=1)
    used: dict[int, list[tuple[int, float]]] = {0: [], 1: []}
    learning_rates = IRRL._learning_rates

    def record(self: IRRL) -> tuple[float, float, float]:
        rates = learning_rates(self)
        used[int(self.seed)].append((self._episode_num, rates[0]))  # type: ignore[arg-type]
        return rates

    monkeypatch.setattr(IRRL, "_learning_rates", record)
    run_seed_batch(specs, log=lambda line: None)
    initial = IRRL.load(os.path.join(specs[0].run_dir, "model.zip"), device="cpu").actor_lr_schedule(1.0)
    for seed in (0, 1):
        # every update of a seed uses the schedule at the fraction of its own episode budget left
        episodes = [count for count, _ in used[seed]]
        assert episodes == sorted(episodes) and set(episodes) == {0, 1, 2, 3}
        assert [rate for _, rate in used[seed]] == pytest.approx([initial * (1 - count / 4) for count in episodes], rel=1e-12)
    # the seeds' episodes end at different steps, so at some steps the two learn at different rates
    assert any(a != b for (a, _), (b, _) in zip(used[0], used[1], strict=False))


def test_train_seeds_on_the_command_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    args = ["train", "--method", "irrl", "--human-policy", "sfm", "--seeds", "0-1", "--episodes", "2"]
    args += ["--eval-every", "1", "--eval-episodes", "2", "--final-episodes", "3", "--out", str(tmp_path), "--quiet"]
    assert main([*args, "--no-plots"]) == 0
    out = capsys.readouterr().out
    assert "2 seeds in one batched process" in out
    row = next(line for line in out.splitlines() if line.startswith("| IRRL (w/o buffer) |"))
    assert row.count("±") >= 2  # mean ± std over the two seeds
    folder = tmp_path / "runs" / "sfm" / "irrl"
    assert {p.name for p in folder.iterdir()} >= {"seed0", "seed1", "table.md", "table.csv", "table.json"}
    for seed in (0, 1):
        record = json.loads((folder / f"seed{seed}" / "run.json").read_text())
        assert record["seed"] == seed and record["episodes"] == 2 and record["timing"]["batched_seeds"] == 2


@pytest.mark.parametrize(
    ("text", "problem"),
    [("3-1", "ends before it starts"), ("0,0", "distinct"), ("a-b", "non-negative seeds"), ("-2", "non-negative")],
)
def test_train_refuses_bad_seed_lists(text: str, problem: str, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        main(["train", "--seeds", text])
    assert problem in capsys.readouterr().err


def test_only_irrl_runs_that_differ_in_their_seed_are_batched(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="only IRRL runs"):
        run_seed_batch([RunSpec(method="sac1", seed=0, out=str(tmp_path))])
    first, second = _specs(tmp_path, [0, 1])
    second.eval_every = 1
    with pytest.raises(ValueError, match=r"differ in \['eval_every'\]"):
        run_seed_batch([first, second])


def test_benchmark_batches_the_seeds_of_each_irrl_method(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    args = ["benchmark", "--methods", "sfm", "irrl", "sac1", "--human-policy", "sfm", "--seeds", "0", "1"]
    args += ["--episodes", "2", "--eval-every", "1", "--eval-episodes", "2", "--final-episodes", "2", "--jobs", "2"]
    assert main([*args, "--batch-seeds", "--out", str(tmp_path), "--no-plots", "--no-progress-bar"]) == 0
    table = (tmp_path / "table.md").read_text()
    assert "| IRRL (w/o buffer) |" in table and "| SAC-1 (w/o buffer) |" in table
    for method, batched in (("irrl", 2), ("sac1", None)):
        for seed in (0, 1):
            record = json.loads((tmp_path / "runs" / "sfm" / method / f"seed{seed}" / "run.json").read_text())
            assert record["episodes"] == 2 and record["timing"].get("batched_seeds") == batched
    # the batch's output is in its first run's log
    assert "irrl/sfm/seed1] done" in (tmp_path / "runs" / "sfm" / "irrl" / "seed0" / "log.txt").read_text()
