"""Bad path arguments of ``sb3-irrl``: a one-line error naming the option and exit status 2, before any work."""

import os
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from sb3_irrl.cli import main
from sb3_irrl.experiments.options import check_input_file, check_output_file, check_output_folder

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture
def a_file(tmp_path: Path) -> Path:
    path = tmp_path / "a_file.txt"
    path.write_text("not a folder\n")
    return path


def _bad_paths(tmp: Path, a_file: Path) -> list[tuple[list[str], str, Path | None]]:
    """(argv, the option the message must name, a path the command must not have created)."""
    under_file = a_file / "out"
    missing = tmp / "missing"
    return [
        (["train", "--method", "sfm", "--out", str(under_file)], "--out", None),
        (["train", "--method", "sfm", "--out", str(a_file)], "--out", None),
        (["train", "--method", "sfm", "--out", str(tmp / "o"), "--config", str(missing / "irrl.yml")], "--config", tmp / "o"),
        (["train", "--method", "sfm", "--out", str(tmp / "o"), "--config", str(tmp)], "--config", tmp / "o"),
        (["benchmark", "--methods", "sfm", "--out", str(under_file)], "--out", None),
        (["evaluate", "--method", "sfm", "--json", str(missing / "m.json")], "--json", missing),
        (["evaluate", "--method", "sfm", "--json", str(tmp)], "--json", None),
        (["evaluate", "--method", "sfm", "--config", str(missing / "c.yml")], "--config", None),
        (["plot", str(tmp), "--out", str(under_file)], "--out", None),
        (["plot", str(a_file)], "FOLDER", None),  # the figures would go under a file
        (["baselines", "--controllers", "sfm", "--output", str(tmp)], "--output", None),
        (["baselines", "--controllers", "sfm", "--json", str(under_file / "m.json")], "--json", None),
        (["online", "--model", str(missing / "m.zip"), "--out", str(tmp / "o")], "--model", tmp / "o"),
        (["online", "--model", str(a_file), "--out", str(under_file)], "--out", None),
        (["online", "--model", str(a_file), "--out", str(tmp / "o"), "--config", str(missing)], "--config", tmp / "o"),
    ]


def test_every_bad_path_argument_is_a_one_line_error(tmp_path: Path, a_file: Path, capsys: pytest.CaptureFixture[str]) -> None:
    cases = _bad_paths(tmp_path, a_file)
    before = sorted(p.name for p in tmp_path.iterdir())
    for argv, option, not_created in cases:
        with pytest.raises(SystemExit) as error:
            main(argv)
        captured = capsys.readouterr()
        lines = captured.err.splitlines()
        assert error.value.code == 2, argv
        assert len(lines) == 1 and lines[0].startswith(f"sb3-irrl {argv[0]}: error: {option} "), (argv, captured.err)
        assert captured.out == "", argv  # refused before anything ran
        assert not_created is None or not not_created.exists(), argv
    assert sorted(p.name for p in tmp_path.iterdir()) == before  # nothing written anywhere


def test_a_good_output_file_and_folder_pass(tmp_path: Path, a_file: Path) -> None:
    check_output_folder(str(tmp_path / "new" / "deeper"), "--out")  # created later by the command
    check_output_folder(str(tmp_path), "--out")
    check_output_file(str(tmp_path / "m.json"), "--json")
    check_output_file(str(a_file), "--json")  # overwritten
    check_input_file(str(a_file), "--config")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a_file.txt"]  # the checks write nothing


def _unwritable(folder: Path) -> list[str]:
    """Make ``folder`` unwritable for a child process: the command prefix that runs the child so.

    Permissions bind everyone but root; root's child gets the folder as a read-only mount in a private mount
    namespace (``unshare -m``), which it cannot write either.
    """
    folder.chmod(0o555)
    if os.geteuid() != 0:
        return []
    if shutil.which("unshare") is None or subprocess.run(["unshare", "-m", "true"], capture_output=True).returncode:
        pytest.skip("root writes anywhere, and no private mount namespace (`unshare -m`) for a read-only folder")
    f = shlex.quote(str(folder))
    mount = f'mount --bind {f} {f} && mount -o remount,bind,ro {f} {f} && exec "$@"'
    return ["unshare", "-m", "--", "sh", "-c", mount, "sh"]


def test_an_unwritable_out_folder_is_refused_before_the_run(tmp_path: Path) -> None:
    locked = tmp_path / "locked"
    locked.mkdir()
    try:
        prefix = _unwritable(locked)
        out = locked / "results"
        env = {**os.environ, "PYTHONPATH": str(ROOT)}
        # the folder is unwritable indeed: creating the output folder fails
        make = subprocess.run(
            [*prefix, sys.executable, "-c", f"import os; os.makedirs({str(out)!r})"], capture_output=True, text=True
        )
        assert make.returncode == 1 and ("Read-only file system" in make.stderr or "Permission denied" in make.stderr)
        code = "import sys; from sb3_irrl.cli import main; sys.exit(main(sys.argv[1:]))"
        argv = ["train", "--method", "sfm", "--final-episodes", "2", "--eval-episodes", "2", "--out", str(out)]
        result = subprocess.run(
            [*prefix, sys.executable, "-c", code, *argv], capture_output=True, text=True, env=env, cwd=tmp_path
        )
        assert result.returncode == 2, result.stderr
        assert result.stderr.splitlines() == [
            f"sb3-irrl train: error: --out {str(out)!r}: the folder {str(locked)!r} cannot be written in "
            "(no write permission or a read-only file system)"
        ]
        assert result.stdout == "" and not out.exists()
    finally:
        locked.chmod(0o755)
