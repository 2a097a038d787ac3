"""The CLI's command registry: runtime commands by table, the others through entry points.

These run with and without the training extra: its absence is simulated where it is
installed, and checked for real where it is not (the runtime's own venv).
"""

from __future__ import annotations

import importlib.metadata as metadata
import importlib.util
import subprocess
import sys
from pathlib import Path

import pytest

from bislim6d.runtime import cli
from bislim6d.runtime.errors import Bislim6dError

RUNTIME_DIR = Path(cli.__file__).resolve().parent
TRAINING_COMMANDS = ["train", "export", "synth", "average", "threshold", "new-config"]
HAS_TRAINING_EXTRA = importlib.util.find_spec("torch") is not None


def run_main(args: list[str], capsys) -> tuple[int, list[str]]:
    """Exit code and stderr lines of the console entry point on ``args``."""
    try:
        cli.main(args)
        code = 0
    except SystemExit as exc:
        code = exc.code
    return code, capsys.readouterr().err.splitlines()


def help_text(capsys) -> str:
    """What ``bislim6d --help`` prints, its lines joined."""
    try:
        cli.main(["--help"])
    except SystemExit as exc:
        assert exc.code == 0
    return " ".join(capsys.readouterr().out.split())


def expected_line(command: str) -> str:
    return f'Error: bislim6d {command} needs the training extra: pip install "bislim6d[train]"'


def test_the_training_commands_are_registered_entry_points() -> None:
    """Fails when the installed metadata is stale (reinstall after editing pyproject.toml)."""
    assert sorted(cli.command_entry_points()) == sorted(TRAINING_COMMANDS)


def test_the_runtime_never_names_the_training_side() -> None:
    for path in RUNTIME_DIR.rglob("*.py"):
        text = path.read_text(encoding="utf-8")
        for name in ("bislim6d.export", "from ..export", "from ...export"):
            assert name not in text, f"{path} names {name}"


def test_help_lists_every_command_without_importing_any() -> None:
    code = (
        "import sys\n"
        "from bislim6d.runtime.cli import main\n"
        "try:\n"
        "    main(['--help'])\n"
        "except SystemExit:\n"
        "    pass\n"
        "loaded = [m for m in sys.modules if m == 'torch' or m.startswith('bislim6d.')]\n"
        "print('LOADED', *sorted(loaded))\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    for name in [*cli.COMMANDS, *TRAINING_COMMANDS]:
        assert f"\n  {name} " in proc.stdout, name
    assert "Train a model from a YAML/TOML CONFIG" in proc.stdout  # help read from the source
    loaded = proc.stdout.split("LOADED")[1].split()
    assert "torch" not in loaded
    assert not [m for m in loaded if m.endswith(".cli") and m != "bislim6d.runtime.cli"], loaded
    assert not [m for m in loaded if ".commands." in m], loaded


@pytest.mark.parametrize("command", TRAINING_COMMANDS)
def test_without_the_extra_a_training_command_says_so_in_one_line(
    command, capsys, monkeypatch
) -> None:
    if HAS_TRAINING_EXTRA:  # simulate its absence: torch is not installed
        installed = cli._installed
        monkeypatch.setattr(cli, "_installed", lambda name: name != "torch" and installed(name))
    for args in ([command], [command, "--help"], [command, "some.yaml", "--force"]):
        assert run_main(args, capsys) == (2, [expected_line(command)])


@pytest.mark.skipif(HAS_TRAINING_EXTRA, reason="the training extra is installed here")
def test_without_the_extra_the_console_script_refuses_in_one_line() -> None:
    for command in TRAINING_COMMANDS:
        code = "from bislim6d.runtime.cli import main; main()"
        proc = subprocess.run(
            [sys.executable, "-c", code, command], capture_output=True, text=True, timeout=60
        )
        assert (proc.returncode, proc.stderr.splitlines()) == (2, [expected_line(command)])


def test_help_marks_the_commands_whose_extra_is_missing(capsys, monkeypatch) -> None:
    monkeypatch.setattr(cli, "_installed", lambda name: True)
    assert "needs bislim6d[train]" not in help_text(capsys)
    monkeypatch.setattr(cli, "_installed", lambda name: False)
    assert help_text(capsys).count("[needs bislim6d[train]]") == len(TRAINING_COMMANDS)


def test_the_training_extra_lists_its_requirements() -> None:
    names = cli.extra_requirements(metadata.distribution("bislim6d"), "train")
    assert {"torch", "moderngl"} <= set(names)
    assert "pytest" not in names  # the [test] extra's


def test_a_command_whose_module_is_missing_gives_one_line() -> None:
    entry_point = metadata.EntryPoint("ghost", "no_such_module_xyz:command", cli.COMMAND_GROUP)
    with pytest.raises(cli.MissingExtraError, match="bislim6d ghost cannot start"):
        cli.load_command("ghost", entry_point)


def test_an_entry_point_that_is_not_a_command_is_refused() -> None:
    entry_point = metadata.EntryPoint("odd", "os.path:join", cli.COMMAND_GROUP)
    with pytest.raises(Bislim6dError, match="not a click command"):
        cli.load_command("odd", entry_point)


def test_unknown_commands_are_usage_errors(capsys) -> None:
    code, lines = run_main(["no-such-command"], capsys)
    assert code == 2 and lines[-1] == "Error: No such command 'no-such-command'."
