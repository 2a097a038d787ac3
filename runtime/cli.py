"""The ``bislim6d`` command line: one click group, each command in its own module.

Commands are imported only when invoked, so ``bislim6d --help`` and the runtime
commands never import torch; the torch-side commands say which extra to install
when torch (or another training dependency) is missing.
"""

from __future__ import annotations

import importlib
import sys

import click

from .errors import Bislim6dError

# command name -> (module, attribute, pip extra it needs or None, one-line help)
COMMANDS: dict[str, tuple[str, str, str | None, str]] = {
    "predict": ("bislim6d.runtime.commands.predict", "predict", None,
                "Estimate poses in images, folders, globs or videos."),
    "benchmark": ("bislim6d.runtime.commands.benchmark", "benchmark", None,
                  "Time each stage of the pipeline on this CPU."),
    "eval": ("bislim6d.runtime.commands.evaluate", "evaluate", None,
             "Score a model on a BOP dataset (2D projection, ADD(-S), 5cm5deg)."),
    "info": ("bislim6d.runtime.commands.info", "info", None,
             "Describe a bislim6d ONNX model."),
    "show": ("bislim6d.runtime.commands.show", "show", None,
             "Draw a BOP dataset's ground truth (box, keypoints, masks) on its images."),
    "labels": ("bislim6d.runtime.commands.labels", "labels", None,
               "Write YOLO6D-format labels for a BOP dataset."),
    "synth": ("bislim6d.export.synth.cli", "synth", "train",
              "Render a synthetic BOP dataset from meshes (headless, CPU)."),
    "train": ("bislim6d.export.cli", "train", "train",
              "Train a BiSlim-6D model (or an ablation variant) from a config."),
    "export": ("bislim6d.export.cli", "export", "train",
               "Export a checkpoint to ONNX (fp32, optionally INT8)."),
    "average": ("bislim6d.export.cli", "average", "train",
                "Average the weights of checkpoints fine-tuned from one model."),
}  # fmt: skip


class LazyGroup(click.Group):
    """A click group whose commands are imported on first use."""

    def list_commands(self, ctx: click.Context) -> list[str]:
        return list(COMMANDS)

    def get_command(self, ctx: click.Context, name: str) -> click.Command | None:
        if name not in COMMANDS:
            return None
        module_name, attribute, extra, _ = COMMANDS[name]
        try:
            module = importlib.import_module(module_name)
        except ImportError as exc:
            missing = exc.name or str(exc)
            if extra is None or missing.startswith("bislim6d"):
                raise
            raise click.ClickException(
                f"'bislim6d {name}' needs {missing}, which is missing: "
                f"pip install 'bislim6d[{extra}]'"
            ) from None
        return getattr(module, attribute)

    def format_commands(self, ctx: click.Context, formatter: click.HelpFormatter) -> None:
        """List commands from COMMANDS without importing them (help stays fast, torch-free)."""
        rows = [(name, help_text) for name, (*_, help_text) in COMMANDS.items()]
        with formatter.section("Commands"):
            formatter.write_dl(rows)


@click.group(cls=LazyGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="bislim6d")
def cli() -> None:
    """bislim6d: real-time 6D object pose estimation from a single RGB image."""


def main() -> None:
    """Console entry point: bad input ends with one clear line, never a traceback."""
    try:
        cli.main(standalone_mode=False)
    except click.exceptions.Abort:
        click.echo("Aborted.", err=True)
        sys.exit(130)
    except click.ClickException as exc:
        exc.show()
        sys.exit(exc.exit_code)
    except Bislim6dError as exc:
        click.echo(f"Error: {exc}", err=True)
        sys.exit(2)
    except SystemExit:
        raise
