"""The built wheel holds every module of runtime/ and export/ and declares the commands.

``make test`` passes the wheel it built in ``BISLIM6D_WHEEL``; run alone, this builds one
(``pip wheel --no-deps``, as ``pip install .`` does). Installing the wheel and running it
is ``.ci/wheel_check.sh``'s part.
"""

from __future__ import annotations

import ast
import configparser
import os
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parents[1]
PACKAGES = {"runtime": "bislim6d/runtime", "export": "bislim6d/export"}
TRAINING_COMMANDS = {"train", "export", "synth", "average", "threshold", "new-config"}


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> zipfile.ZipFile:
    given = os.environ.get("BISLIM6D_WHEEL")
    if given:
        return zipfile.ZipFile(given)
    out = tmp_path_factory.mktemp("wheel")
    command = [sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(out), "."]
    proc = subprocess.run(command, cwd=REPO_ROOT, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    (path,) = out.glob("bislim6d-*.whl")
    return zipfile.ZipFile(path)


def entry_points(wheel: zipfile.ZipFile) -> configparser.ConfigParser:
    (name,) = [n for n in wheel.namelist() if n.endswith(".dist-info/entry_points.txt")]
    parser = configparser.ConfigParser(delimiters=("=",))
    parser.read_string(wheel.read(name).decode())
    return parser


def test_every_module_is_in_the_wheel(wheel: zipfile.ZipFile) -> None:
    expected = {
        f"{target}/{path.relative_to(REPO_ROOT / folder).as_posix()}"
        for folder, target in PACKAGES.items()
        for path in (REPO_ROOT / folder).rglob("*.py")
        if "__pycache__" not in path.parts
    }
    missing = sorted(expected - set(wheel.namelist()))
    assert not missing, f"modules left out of the wheel: {missing}"


def test_the_wheel_declares_the_console_script_and_the_training_commands(
    wheel: zipfile.ZipFile,
) -> None:
    declared = entry_points(wheel)
    assert declared["console_scripts"]["bislim6d"] == "bislim6d.runtime.cli:main"
    commands = dict(declared["bislim6d.commands"])
    assert set(commands) == TRAINING_COMMANDS
    for name, value in commands.items():
        module, _, function = value.partition(":")
        source = wheel.read(module.replace(".", "/") + ".py").decode()
        defined = {n.name for n in ast.parse(source).body if isinstance(n, ast.FunctionDef)}
        assert function in defined, f"{name}: {value} is not defined in the wheel"
