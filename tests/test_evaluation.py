"""Navigation metrics: hand-built episodes, CrowdNav's own outcomes, models vs controllers, tables, CLI."""

import csv
import io
import json
import math
import os

import numpy as np
import pytest
import torch

from sb3_irrl.cli import main as cli_main
from sb3_irrl.controllers import LinearPolicy, SocialForcePolicy
from sb3_irrl.envs import CrowdNavEnv
from sb3_irrl.evaluation import (
    EpisodeRecord,
    NavigationMetrics,
    aggregate_metrics,
    evaluate_navigation,
    format_table,
    summarize_episodes,
)
from sb3_irrl.wrappers import ResidualActionWrapper

torch.set_num_threads(1)

FIXTURES = os.path.join(os.path.dirname(__file__), "fixtures", "crowdnav")


def hand_built_episodes():
    # success after 3 steps with a discomfort penalty at t=1; collision at t=1; timeout of 4 zero steps
    return [
        EpisodeRecord.from_rewards([0.0, -0.01, 1.0], "success", case=0),
        EpisodeRecord.from_rewards([0.0, 0.0, 0.0, 0.0, 1.0], "success", case=1, time=1.25),
        EpisodeRecord.from_rewards([0.0, -0.25], "collision", case=2),
        EpisodeRecord.from_rewards([0.0] * 4, "timeout", case=3),
    ]


def test_episode_record_returns():
    record = EpisodeRecord.from_rewards([0.0, -0.01, 1.0], "success", time_step=0.25, v_pref=1.0)
    assert record.steps == 3
    assert record.time == pytest.approx(0.75)
    assert record.discounted_return == pytest.approx(-0.01 * 0.99 + 0.99**2)
    assert record.crowdnav_return == pytest.approx(-0.01 * 0.9**0.25 + 0.9**0.5)
    # CrowdNav's exponent is t * dt * v_pref
    record = EpisodeRecord.from_rewards([0.0, 1.0], "success", time_step=0.5, v_pref=2.0)
    assert record.crowdnav_return == pytest.approx(0.9**1.0)
    with pytest.raises(ValueError, match="outcome"):
        EpisodeRecord.from_rewards([0.0], "crash")


def test_metrics_on_hand_built_episodes():
    metrics = summarize_episodes(hand_built_episodes())
    assert metrics.n_episodes == 4
    assert metrics.success_rate == 0.5
    assert metrics.collision_rate == 0.25
    assert metrics.timeout_rate == 0.25
    assert metrics.nav_time == pytest.approx((0.75 + 1.25) / 2)  # successes only
    returns = [-0.01 * 0.99 + 0.99**2, 0.99**4, -0.25 * 0.99, 0.0]
    assert metrics.return_ == pytest.approx(np.mean(returns))
    crowdnav = [-0.01 * 0.9**0.25 + 0.9**0.5, 0.9**1.0, -0.25 * 0.9**0.25, 0.0]
    assert metrics.crowdnav_return == pytest.approx(np.mean(crowdnav))
    assert metrics.as_dict()["return"] == metrics.return_
    assert len(metrics.episodes_as_dicts()) == 4
    json.dumps(metrics.episodes_as_dicts())
    no_success = summarize_episodes([EpisodeRecord.from_rewards([-0.25], "collision")])
    assert math.isnan(no_success.nav_time)
    with pytest.raises(ValueError):
        summarize_episodes([])


def test_aggregate_and_tables():
    first = summarize_episodes(hand_built_episodes())
    second = summarize_episodes(hand_built_episodes()[:2])  # two successes
    agg = aggregate_metrics([first, second])
    assert agg.n_runs == 2 and agg.n_episodes == 6
    assert agg.mean["success_rate"] == pytest.approx(0.75)
    assert agg.std["success_rate"] == pytest.approx(0.25)  # population std of (0.5, 1.0)
    assert aggregate_metrics([first, second], ddof=1).std["success_rate"] == pytest.approx(math.sqrt(0.125))
    single = aggregate_metrics(first)
    assert single.std["collision_rate"] == 0.0

    rows = {"SFM (base policy)": {"SFM pedestrians": first, "ORCA pedestrians": [first, second]}}
    markdown = format_table(rows)
    lines = markdown.strip().splitlines()
    assert len(lines) == 3
    assert lines[0].startswith("| Method | SFM pedestrians: Success")
    assert "| SFM (base policy) | 0.500 ± 0.000 | 0.250 ± 0.000 | 1.00 ± 0.00 |" in lines[2]
    assert "0.750 ± 0.250" in lines[2]
    parsed = list(csv.DictReader(io.StringIO(format_table(rows, fmt="csv"))))
    assert [r["scenario"] for r in parsed] == ["SFM pedestrians", "ORCA pedestrians"]
    assert float(parsed[1]["success_rate_mean"]) == pytest.approx(0.75)
    assert float(parsed[1]["success_rate_std"]) == pytest.approx(0.25)
    assert int(parsed[1]["n_runs"]) == 2
    with pytest.raises(ValueError, match="columns"):
        format_table(rows, columns=["speed"])
    with pytest.raises(ValueError, match="fmt"):
        format_table(rows, fmt="latex")


def test_matches_crowdnav_reference_outcomes_and_returns():
    with open(os.path.join(FIXTURES, "ref500_linear_v1.json")) as file:
        reference = json.load(file)["episodes"][:60]
    env = CrowdNavEnv(human_policy="orca", robot_visible=True)
    metrics = evaluate_navigation(LinearPolicy(), env, n_episodes=len(reference))
    for record, ref in zip(metrics.episodes, reference, strict=True):
        assert record.case == ref["case"]
        assert record.outcome == ref["outcome"]
        assert record.steps == ref["steps"]
        assert record.discounted_return == pytest.approx(ref["ret_g099"], abs=1e-6)
        assert record.crowdnav_return == pytest.approx(ref["ret_crowdnav"], abs=1e-6)


def test_controller_and_case_selection():
    env = CrowdNavEnv(human_policy="orca")
    metrics = evaluate_navigation(SocialForcePolicy(), env, cases=[3, 7, 3])
    assert [r.case for r in metrics.episodes] == [3, 7, 3]
    assert metrics.episodes[0] == metrics.episodes[2]  # same case, same deterministic episode
    assert all(r.steps <= 97 for r in metrics.episodes)
    assert all(r.outcome in ("success", "collision", "timeout") for r in metrics.episodes)
    shifted = evaluate_navigation(SocialForcePolicy(), env, n_episodes=2, first_case=7)
    assert shifted.episodes[0] == metrics.episodes[1]


def test_validation_cases_are_disjoint_from_test_cases():
    env = CrowdNavEnv(human_policy="sfm")
    val = evaluate_navigation(SocialForcePolicy(), env, n_episodes=20, phase="val")
    again = evaluate_navigation(SocialForcePolicy(), env, n_episodes=20, phase="val")
    assert [(r.steps, r.outcome) for r in val.episodes] == [(r.steps, r.outcome) for r in again.episodes]
    # CrowdNav seeds val case k with k and test case k with 1000 + k: other crowds
    for case in range(20):
        test_obs, _ = env.reset(options={"case": case})
        val_obs, _ = env.reset(options={"case": case, "phase": "val"})
        assert not np.allclose(test_obs["humans"], val_obs["humans"])
    with pytest.raises(ValueError, match="phase"):
        env.reset(options={"case": 0, "phase": "validation"})


def test_model_with_predict_is_deterministic():
    from stable_baselines3 import SAC

    env = ResidualActionWrapper(CrowdNavEnv(human_policy="orca"), SocialForcePolicy())
    model = SAC("MultiInputPolicy", env, policy_kwargs={"net_arch": [16]}, seed=0)
    first = evaluate_navigation(model, env, n_episodes=3)
    second = evaluate_navigation(model, env, n_episodes=3)
    assert first.episodes == second.episodes
    assert isinstance(first, NavigationMetrics)


def test_bad_inputs():
    env = CrowdNavEnv(human_policy="orca")
    with pytest.raises(ValueError, match="n_episodes"):
        evaluate_navigation(LinearPolicy(), env, n_episodes=0)
    with pytest.raises(ValueError, match="predict"):
        evaluate_navigation(42, env, n_episodes=1)


def test_cli_baselines_prints_table(capsys, tmp_path):
    out = tmp_path / "table.md"
    dump = tmp_path / "runs.json"
    code = cli_main(
        [
            "baselines",
            "--episodes",
            "4",
            "--controllers",
            "linear",
            "sfm",
            "--quiet",
            "--output",
            str(out),
            "--json",
            str(dump),
        ]
    )
    assert code == 0
    printed = capsys.readouterr().out
    lines = printed.strip().splitlines()
    assert lines[0].startswith("| Method | SFM pedestrians: Success")
    assert "ORCA pedestrians: Return" in lines[0]
    assert lines[2].startswith("| Linear |") and lines[3].startswith("| SFM (base policy) |")
    assert out.read_text() == printed
    assert len(json.loads(dump.read_text())) == 4
    with pytest.raises(SystemExit):
        cli_main(["baselines", "--controllers", "nonsense"])
