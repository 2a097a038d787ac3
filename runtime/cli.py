"""The ``bislim6d`` command line: one click group, each command imported only when invoked.

The runtime's own commands are listed in ``COMMANDS``. Other commands (the training
side's train, export, synth, average and threshold) come from the ``bislim6d.commands``
entry-point group declared in pyproject.toml, so the runtime never names the modules
behind them.
Those that this distribution registers need its training extra; without it they end in
one line that says how to install it. ``bislim6d --help`` lists every command without
importing any, so it stays fast and torch-free.
"""

from __future__ import annotations

import ast
import importlib
import importlib.metadata as metadata
import importlib.util
import re
import sys
import warnings
from pathlib import Path

import click

from .errors import Bislim6dError, Bislim6dWarning

#: The runtime's commands: name -> (module, attribute, one-line help).
COMMANDS: dict[str, tuple[str, str, str]] = {
    "predict": ("bislim6d.runtime.commands.predict", "predict",
                "Estimate poses in images, folders, globs or videos."),
    "benchmark": ("bislim6d.runtime.commands.benchmark", "benchmark",
                  "Time each stage of the pipeline on this CPU."),
    "eval": ("bislim6d.runtime.commands.evaluate", "evaluate",
             "Score a model on a BOP dataset (2D projection, ADD(-S), 5cm5deg)."),
    "contours": ("bislim6d.runtime.commands.contours", "contours",
                 "Build the contour models that --refine region aligns with images."),
    "info": ("bislim6d.runtime.commands.info", "info",
             "Describe a bislim6d ONNX model."),
    "show": ("bislim6d.runtime.commands.show", "show",
             "Draw a BOP dataset's ground truth (box, keypoints, masks) on its images."),
    "labels": ("bislim6d.runtime.commands.labels", "labels",
               "Write YOLO6D-format labels for a BOP dataset."),
}  # fmt: skip

#: Entry-point group of the commands that are added to ``bislim6d`` from outside the runtime.
COMMAND_GROUP = "bislim6d.commands"
#: This distribution, and the extra that the commands it registers in COMMAND_GROUP need.
DISTRIBUTION = "bislim6d"
TRAINING_EXTRA = "train"

_REQUIREMENT_NAME = re.compile(r"\s*([A-Za-z0-9][A-Za-z0-9._-]*)")
_EXTRA_MARKER = re.compile(r"""extra\s*==\s*["']([^"']+)["']""")


class MissingExtraError(Bislim6dError):
    """A command whose optional dependencies are not installed."""


def command_entry_points() -> dict[str, metadata.EntryPoint]:
    """The commands registered in COMMAND_GROUP, by name (a runtime command's name wins)."""
    found: dict[str, metadata.EntryPoint] = {}
    for entry_point in metadata.entry_points(group=COMMAND_GROUP):
        if entry_point.name not in COMMANDS:
            found.setdefault(entry_point.name, entry_point)
    return found


def extra_requirements(distribution: metadata.Distribution, extra: str) -> list[str]:
    """Names of the requirements that ``distribution`` declares for ``extra``."""
    names = []
    for requirement in distribution.requires or []:
        _, _, marker = requirement.partition(";")
        match = _REQUIREMENT_NAME.match(requirement)
        if match and extra in _EXTRA_MARKER.findall(marker):
            names.append(match.group(1))
    return names


def _installed(name: str) -> bool:
    try:
        metadata.distribution(name)
    except metadata.PackageNotFoundError:
        return False
    return True


def missing_requirements(entry_point: metadata.EntryPoint) -> list[str]:
    """The training extra's requirements that are not installed, for this distribution's
    commands (a command registered by another distribution brings its own)."""
    distribution = entry_point.dist
    if distribution is None or distribution.name != DISTRIBUTION:
        return []
    return [n for n in extra_requirements(distribution, TRAINING_EXTRA) if not _installed(n)]


def needs_extra_message(name: str) -> str:
    """The one line for a command whose extra is missing."""
    return (
        f'bislim6d {name} needs the training extra: pip install "{DISTRIBUTION}[{TRAINING_EXTRA}]"'
    )


def load_command(name: str, entry_point: metadata.EntryPoint) -> click.Command:
    """Import the command behind ``entry_point``, after checking that its extra is installed."""
    if missing_requirements(entry_point):
        raise MissingExtraError(needs_extra_message(name))
    try:
        command = entry_point.load()
    except ImportError as exc:
        if (exc.name or "").startswith(DISTRIBUTION):
            raise
        raise MissingExtraError(f"bislim6d {name} cannot start: {exc}") from None
    if not isinstance(command, click.Command):
        raise Bislim6dError(f"entry point {entry_point.value} of {name!r} is not a click command")
    return command


def source_help(entry_point: metadata.EntryPoint) -> str:
    """The docstring of the function behind ``entry_point`` (click's help for the command),
    read from its source file.

    Reading instead of importing keeps ``bislim6d --help`` free of the commands' imports.
    Returns "" when the source cannot be found or has no such function.
    """
    try:
        spec = importlib.util.find_spec(entry_point.module)
        source = Path(spec.origin).read_text(encoding="utf-8") if spec and spec.origin else ""
        tree = ast.parse(source)
    except (ImportError, ValueError, OSError, SyntaxError):
        return ""
    for node in tree.body:
        if isinstance(node, ast.FunctionDef) and node.name == entry_point.attr:
            return ast.get_docstring(node) or ""
    return ""


class LazyGroup(click.Group):
    """A click group whose commands are imported on first use."""

    def list_commands(self, ctx: click.Context) -> list[str]:
        return [*COMMANDS, *sorted(command_entry_points())]

    def get_command(self, ctx: click.Context, name: str) -> click.Command | None:
        if name in COMMANDS:
            module, attribute, _ = COMMANDS[name]
            return getattr(importlib.import_module(module), attribute)
        entry_point = command_entry_points().get(name)
        return None if entry_point is None else load_command(name, entry_point)

    def format_commands(self, ctx: click.Context, formatter: click.HelpFormatter) -> None:
        """List every command with its help line, importing none of them."""
        rows = [(name, help_text) for name, (*_, help_text) in COMMANDS.items()]
        for name, entry_point in sorted(command_entry_points().items()):
            help_text = " ".join(source_help(entry_point).split("\n\n")[0].split())
            if missing_requirements(entry_point):
                help_text += f" [needs {DISTRIBUTION}[{TRAINING_EXTRA}]]"
            rows.append((name, help_text))
        with formatter.section("Commands"):
            formatter.write_dl(rows)


@click.group(cls=LazyGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name=DISTRIBUTION)
def cli() -> None:
    """bislim6d: real-time 6D object pose estimation from a single RGB image."""


_PYTHON_SHOWWARNING = warnings.showwarning


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    """Our warnings as one ``Warning: ...`` line on stderr; others as Python shows them."""
    if issubclass(category, Bislim6dWarning):
        click.echo(f"Warning: {message}", err=True)
    else:
        _PYTHON_SHOWWARNING(message, category, filename, lineno, file, line)


def main(args: list[str] | None = None) -> None:
    """Console entry point: bad input ends with one clear line, never a traceback; what a
    run works around, with one ``Warning:`` line.

    Args:
        args: the command line without the program name (default: ``sys.argv[1:]``).
    """
    warnings.showwarning = _show_warning
    try:
        cli.main(args, prog_name="bislim6d", standalone_mode=False)
    except click.exceptions.Abort:
        click.echo("Aborted.", err=True)
        sys.exit(130)
    except click.ClickException as exc:
        exc.show()
        sys.exit(exc.exit_code)
    except Bislim6dError as exc:
        click.echo(f"Error: {exc}", err=True)
        sys.exit(2)
    except OSError as exc:  # e.g. stdout on a full disk (click itself ends a closed pipe)
        where = f"{exc.filename}: " if exc.filename else ""
        click.echo(f"Error: {where}{exc.strerror or exc}", err=True)
        sys.exit(2)
