"""The package's layers, its light imports and its old import paths (saved models pickle class paths)."""

import ast
import subprocess
import sys
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "sb3_irrl"
ROOT = PACKAGE.parent

#: Lower layers first: a module may import its own layer and the layers below, never one above.
LAYERS = {
    "common": 0,
    "envs": 1,
    "controllers": 2,
    "wrappers": 3,
    "evaluation": 3,
    "policies": 4,
    "algorithms": 5,
    "robot": 6,
    "experiments": 6,
    "cli": 7,
    "zoo": 7,
    "hyperparams_opt": 7,
}
#: Old module paths kept importable for saved models and scripts; they resolve upward on first use.
ALIASES = {"sb3_irrl.policies.actor_critic"}
#: The robot bridge needs only the task and the shared code.
ROBOT_MAY_IMPORT = {"common", "envs", "robot"}
#: Lines a module may have: a longer one is split by concern.
MAX_LINES = 400
#: Modules over :data:`MAX_LINES` that hold one concern (and the concern): what they hold does not split further.
ONE_CONCERN = {
    "algorithms/irrl/actor_critic.py": "IRRL's actor and critic networks",
    "algorithms/irrl/batched.py": "K IRRL learners stepped as one",
    "algorithms/irrl/irrl.py": "the IRRL class: its documented arguments, setup and learn (update, checks, state apart)",
    "experiments/commands.py": "the sb3-irrl subcommands: each one's parser and runner (shared options apart)",
    "envs/crowd_nav.py": "the simulator's reset, step and observation (sampling, crowd models, rendering apart)",
    "robot/ros_env.py": "the robot as a gymnasium environment (node, I/O, motions, recorder apart)",
}


def _modules() -> list[tuple[str, Path]]:
    found = []
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = path.relative_to(ROOT).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        found.append((name, path))
    return found


def _imports(path: Path) -> list[str]:
    names = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.append(node.module)
            names += [f"{node.module}.{alias.name}" for alias in node.names]
        elif isinstance(node, ast.Import):
            names += [alias.name for alias in node.names]
    return [name for name in names if name.startswith("sb3_irrl.")]


def _layer(module: str) -> str | None:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 and parts[1] in LAYERS else None


def _is_module(name: str) -> bool:
    path = ROOT.joinpath(*name.split("."))
    return path.with_suffix(".py").is_file() or (path / "__init__.py").is_file()


def test_no_import_from_a_lower_layer_to_a_higher_one() -> None:
    wrong = []
    for module, path in _modules():
        here = _layer(module)
        if here is None or module in ALIASES:
            continue
        for target in _imports(path):
            there = _layer(target)
            if there is not None and LAYERS[there] > LAYERS[here]:
                wrong.append(f"{module} imports {target}")
            if here == "robot" and there is not None and there not in ROBOT_MAY_IMPORT:
                wrong.append(f"{module} (robot) imports {target}")
    assert not wrong, "\n".join(wrong)


def test_no_long_module_mixes_concerns() -> None:
    long = {}
    for _, path in _modules():
        lines = len(path.read_text(encoding="utf-8").splitlines())
        if lines > MAX_LINES and path.relative_to(PACKAGE).as_posix() not in ONE_CONCERN:
            long[path.relative_to(PACKAGE).as_posix()] = lines
    assert not long, f"modules over {MAX_LINES} lines: split them by concern (or list them in ONE_CONCERN): {long}"


def test_no_sub_package_imports_a_siblings_internals() -> None:
    """``sb3_irrl.P.X.*`` may use ``sb3_irrl.P.Y`` (its package, public names) but not ``sb3_irrl.P.Y.module``."""
    wrong = []
    for module, path in _modules():
        parts = module.split(".")
        if len(parts) < 3 or module in ALIASES:
            continue
        for target in _imports(path):
            other = target.split(".")
            is_sibling = len(other) >= 4 and other[1] == parts[1] and other[2] != parts[2]
            if is_sibling and (ROOT / other[0] / other[1] / other[2]).is_dir() and _is_module(".".join(other[:4])):
                wrong.append(f"{module} imports {target}")
    assert not wrong, "\n".join(wrong)


@pytest.mark.parametrize("module", ["sb3_irrl", "sb3_irrl.robot.safety", "sb3_irrl.cli", "sb3_irrl.envs"])
def test_light_processes_do_not_import_torch(module: str) -> None:
    code = f"import sys, {module}; print('torch' in sys.modules, 'stable_baselines3' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT)
    assert out.stdout.split() == ["False", "False"]


def test_old_import_paths_still_work() -> None:
    from sb3_irrl.algorithms.irrl.actor_critic import QCritic, SquashedGaussianActor
    from sb3_irrl.algorithms.sac1.incremental import LatestTransitionMixin
    from sb3_irrl.common.incremental import LatestTransitionMixin as Moved
    from sb3_irrl.policies import actor_critic
    from sb3_irrl.policies.residual_start import GNNActorCriticPolicy
    from sb3_irrl.zoo import GNNActorCriticPolicy as ZooPolicy
    from sb3_irrl.zoo import ZooPPO, load_hyperparams

    assert actor_critic.QCritic is QCritic and actor_critic.SquashedGaussianActor is SquashedGaussianActor
    assert LatestTransitionMixin is Moved and ZooPolicy is GNNActorCriticPolicy
    assert ZooPPO.policy_aliases["GNNPolicy"] is GNNActorCriticPolicy and callable(load_hyperparams)


def test_split_modules_keep_their_import_paths() -> None:
    from sb3_irrl import evaluation
    from sb3_irrl.evaluation import metrics, rollout, tables
    from sb3_irrl.experiments import commands, options, runner, spec

    assert evaluation.EpisodeRecord is metrics.EpisodeRecord and evaluation.NavigationMetrics is metrics.NavigationMetrics
    assert evaluation.evaluate_navigation is rollout.evaluate_navigation and evaluation.format_table is tables.format_table
    assert evaluation._COLUMNS is tables.TABLE_COLUMNS and evaluation.PAPER_COLUMNS is tables.PAPER_COLUMNS
    assert commands.BENCHMARK_DEFAULTS is options.BENCHMARK_DEFAULTS and commands.QUICK_PRESET is options.QUICK_PRESET
    assert runner.RunSpec is spec.RunSpec and callable(runner.run_experiment) and callable(runner.main)


def test_a_saved_model_of_the_current_format_loads() -> None:
    from sb3_irrl import IRRL

    path = ROOT / "experiments" / "results" / "robot_pretrain" / "sfm_seed0_model.zip"
    model = IRRL.load(path, device="cpu")
    assert type(model.policy).__module__ == "sb3_irrl.algorithms.irrl.policies"
    assert model.observation_space["base_action"].shape == (2,)


def test_the_pedestrian_model_has_one_name() -> None:
    from sb3_irrl.envs import CrowdNavEnv
    from sb3_irrl.envs.task import DEFAULT_HUMAN_POLICY, CrowdNavTask
    from sb3_irrl.experiments.runner import RunSpec
    from sb3_irrl.robot.config import load_config

    assert DEFAULT_HUMAN_POLICY == "sfm" and CrowdNavEnv().human_policy == "sfm" and CrowdNavTask().human_policy == "sfm"
    for build in (
        lambda: CrowdNavEnv(pedestrians="orca"),  # type: ignore[call-arg]
        lambda: CrowdNavTask.from_kwargs({"crowd": "orca"}),
        lambda: RunSpec(method="irrl", pedestrians="orca"),  # type: ignore[call-arg]
        lambda: load_config(overrides={"hybrid": {"pedestrians": "orca"}}),
    ):
        with pytest.raises(ValueError, match="'human_policy'"):
            build()
    with pytest.raises(ValueError, match="unknown human_policy"):
        CrowdNavEnv(human_policy="cooperative")  # type: ignore[arg-type]


@pytest.mark.parametrize("argv", [["baselines", "--crowds", "orca"], ["train", "--pedestrians", "orca"]])
def test_old_command_line_options_name_the_new_one(argv: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    from sb3_irrl.cli import main

    with pytest.raises(SystemExit) as error:
        main(argv)
    assert error.value.code == 2 and "--human-policy" in capsys.readouterr().err
