"""Torch-side commands: ``bislim6d train``, ``bislim6d export`` and ``bislim6d average``.

Every input is checked before any work or output starts; bad input ends in one
``Error: ...`` line and exit code 2, as in the runtime's commands.
"""

from __future__ import annotations

import dataclasses
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, TypeVar

import click
import numpy as np
from tqdm import tqdm

from bislim6d.runtime.commands.options import Probability
from bislim6d.runtime.contract import ModelSpec
from bislim6d.runtime.errors import Bislim6dError
from bislim6d.runtime.estimator import REFINEMENTS

if TYPE_CHECKING:
    from .data import DataSource
    from .train import Trainer

#: The augmentation preview that ``train --preview`` writes into the run folder; it does
#: not make the folder a run, so that ``train CONFIG`` can follow it.
PREVIEW_FILE = "augment_preview.png"
#: What loading a config, checkpoint or dataset raises for bad input.
INPUT_ERRORS = (ValueError, OSError, Bislim6dError)

T = TypeVar("T")


class CommandError(click.ClickException):
    """Bad input to a training command: one ``Error: ...`` line, exit code 2."""

    exit_code = 2


def check_output(path: Path, force: bool) -> None:
    """Refuse an output file that exists (unless ``force``), is a folder, or cannot be written.

    Creates the missing parent folders and writes and removes a probe file there, so an
    output that cannot be written fails before the work, not after it.
    """
    if path.is_dir():
        raise CommandError(f"{path} is a folder: give a file name")
    if path.exists() and not force:
        raise CommandError(f"{path} exists: pass --force to overwrite it")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=path.parent, prefix=f".{path.name}.", suffix=".probe"):
            pass
    except OSError as exc:
        raise CommandError(f"{path}: cannot write there ({exc.strerror or exc})") from None


def _run_dir(out: str | None, config_out: str, name: str, resume: bool, check: bool) -> Path:
    """runs/train/NAME; a new run never reuses a folder holding files (an augmentation
    preview aside), --resume requires a last.pt there; the folder must be writable.

    ``check``: whether to check (process 0 of a torchrun run checks for all of them).
    """
    run_dir = Path(out) if out else Path(config_out) / name
    if not check:
        return run_dir
    if run_dir.exists() and not run_dir.is_dir():
        raise CommandError(f"{run_dir} is a file, not a run folder")
    if resume and not (run_dir / "last.pt").is_file():
        raise CommandError(f"{run_dir}: nothing to resume (no last.pt)")
    held = [p for p in run_dir.iterdir() if p.name != PREVIEW_FILE] if run_dir.is_dir() else []
    if not resume and held:
        raise CommandError(
            f"{run_dir} already holds a run: pass --resume to continue it or --out for a new one"
        )
    check_output(run_dir / "last.pt", force=True)
    return run_dir


@click.command()
@click.argument("config", type=click.Path(exists=True, dir_okay=False))
@click.option(
    "--set",
    "overrides",
    multiple=True,
    metavar="KEY=VALUE",
    help="Override a config value, e.g. --set schedule.epochs=10 (repeatable).",
)
@click.option(
    "--out", type=click.Path(file_okay=False), help="Run folder (default runs/train/NAME)."
)
@click.option("--resume", is_flag=True, help="Continue the run in the run folder from last.pt.")
@click.option("--no-val", is_flag=True, help="Skip validation (best.pt = last epoch).")
@click.option(
    "--max-steps",
    type=click.IntRange(min=1),
    help="Stop after this many optimiser steps and save (for smoke tests).",
)
@click.option(
    "--preview",
    type=click.IntRange(min=1),
    metavar="N",
    help=f"Only write a grid of N augmented samples with their targets ({PREVIEW_FILE} in "
    "the run folder, which a run can then use).",
)
def train(
    config: str,
    overrides: tuple[str, ...],
    out: str | None,
    resume: bool,
    no_val: bool,
    max_steps: int | None,
    preview: int | None,
) -> None:
    """Train a model from a YAML/TOML CONFIG (see configs/).

    Under ``torchrun --nproc_per_node N`` the N processes train one model together
    (DistributedDataParallel); process 0 logs and writes the run folder.
    """
    from .config import load_config
    from .distributed import Cluster, stop_process_group
    from .train import Trainer
    from .validate import make_validator

    try:
        cfg = load_config(config, overrides)
        cluster = Cluster.from_env()
    except INPUT_ERRORS as exc:
        raise CommandError(str(exc)) from None
    if preview:
        folder = Path(out) if out else Path(cfg.out) / cfg.name
        if cluster.is_main:
            check_output(folder / PREVIEW_FILE, force=True)
            _write_preview(cfg, folder / PREVIEW_FILE, preview)
        return
    run_dir = _run_dir(out, cfg.out, cfg.name, resume, check=cluster.is_main)
    validator = None
    if cluster.is_main and not no_val and cfg.data.val is not None:
        validator = make_validator(run_dir)
    try:
        trainer = Trainer(cfg, run_dir, validator, resume=resume, cluster=cluster)
    except INPUT_ERRORS as exc:
        raise CommandError(str(exc)) from None
    try:
        _announce(trainer, run_dir)
        trainer.run(max_steps)
    finally:
        stop_process_group()
    if not cluster.is_main:
        return
    from .plots import plot_history

    plot_history(trainer.history, run_dir / "curves.png")
    saved = [str(run_dir / name) for name in ("last.pt", "best.pt") if (run_dir / name).is_file()]
    click.echo(f"done: {', '.join(saved) or 'no checkpoint saved'}")


def _announce(trainer: Trainer, run_dir: Path) -> None:
    """One line on what is being trained, from process 0."""
    cfg, cluster = trainer.config, trainer.cluster
    if not cluster.is_main:
        return
    processes = f" x {cluster.world_size} processes" if cluster.distributed else ""
    click.echo(
        f"training {cfg.network}-{cfg.size} at {cfg.input_size} on {len(trainer.dataset)} "
        f"frames, {trainer.steps_per_epoch} steps/epoch of {cfg.schedule.batch_size} "
        f"frames{processes}, into {run_dir}"
    )


def _write_preview(cfg, path: Path, count: int) -> None:
    from .preview import write_augmentation_grid
    from .train import training_dataset

    try:
        dataset = training_dataset(cfg)
    except INPUT_ERRORS as exc:
        raise CommandError(str(exc)) from None
    write_augmentation_grid(dataset, count, path)
    click.echo(f"wrote {path} ({count} augmented samples with their target boxes)")


def _calibration_images(calib: str | None, count: int) -> list[Path]:
    """The calibration images of --calib (none without it); ValueError if it holds none."""
    if calib is None:
        return []
    from .quantize import calibration_images

    return calibration_images(Path(calib), count)


def _parity_inputs(spec: ModelSpec, calib_images: list[Path], count: int = 4) -> np.ndarray:
    """The first calibration images preprocessed like the runtime, else seeded random inputs."""
    H, W = spec.input_size
    if not calib_images:
        return np.random.default_rng(0).random((count, 3, H, W), dtype=np.float32)
    from bislim6d.runtime.image import read_image
    from bislim6d.runtime.letterbox import Letterbox, input_tensor

    tensors = []
    for path in calib_images[:count]:
        image = read_image(path)
        canvas = Letterbox.fit(image.shape[:2], spec.input_size).apply(image, spec.pad_value)
        tensors.append(input_tensor(canvas))
    return np.concatenate(tensors)


def parse_input_size(ctx, param, value: str | None) -> tuple[int, int] | None:
    """'480x640' -> (480, 640); both sides positive multiples of 32 (the coarsest stride)."""
    if value is None:
        return None
    try:
        H, W = (int(side) for side in value.lower().split("x"))
    except ValueError:
        raise click.BadParameter(f"{value!r}: expected HxW, e.g. 480x640") from None
    if min(H, W) <= 0 or H % 32 or W % 32:
        raise click.BadParameter(f"{value!r}: H and W must be positive multiples of 32")
    return H, W


@click.command()
@click.argument("checkpoint", type=click.Path(exists=True, dir_okay=False))
@click.option(
    "--out",
    "out_path",
    type=click.Path(dir_okay=False),
    help="Output .onnx (default: next to the checkpoint, named after the run).",
)
@click.option("--int8", is_flag=True, help="Also write an INT8 (static QDQ) model, *_int8.onnx.")
@click.option(
    "--calib",
    type=click.Path(exists=True, file_okay=False),
    help="Folder of real images for INT8 calibration and the parity check.",
)
@click.option(
    "--calib-count",
    type=click.IntRange(min=1),
    default=64,
    show_default=True,
    help="Calibration images to use.",
)
@click.option(
    "--calib-method",
    type=click.Choice(["minmax", "percentile"]),
    default="minmax",
    show_default=True,
    help="How INT8 activation ranges are chosen: the whole range seen, or its central 99.999%.",
)
@click.option(
    "--int8-keep-fp32",
    "keep_fp32",
    multiple=True,
    metavar="PREFIX",
    help="Leave the nodes whose names start with PREFIX in fp32 too, e.g. "
    "/backbone/body/_blocks.0/ (repeatable; the heads always stay fp32).",
)
@click.option("--raw-weights", is_flag=True, help="Export the raw weights instead of the EMA.")
@click.option(
    "--input-size",
    callback=parse_input_size,
    help="Network input HxW, e.g. 480x640 (multiples of 32) [default: the training size].",
)
@click.option("--force", is_flag=True, help="Overwrite existing output files.")
def export(
    checkpoint: str,
    out_path: str | None,
    int8: bool,
    calib: str | None,
    calib_count: int,
    calib_method: str,
    keep_fp32: tuple[str, ...],
    raw_weights: bool,
    input_size: tuple[int, int] | None,
    force: bool,
) -> None:
    """Export a training CHECKPOINT to a bislim6d ONNX model, with a parity check."""
    from .checkpoint import checkpoint_config, load_checkpoint, model_from_checkpoint
    from .onnx_export import (
        compare_outputs,
        default_camera,
        export_onnx,
        model_spec,
        run_onnx,
        run_torch,
        training_objects,
    )

    if int8 and calib is None:
        raise CommandError("--int8 needs --calib FOLDER of real images")
    if keep_fp32 and not int8:
        raise CommandError("--int8-keep-fp32 applies to the INT8 model: add --int8")
    try:
        state = load_checkpoint(checkpoint)
        config = checkpoint_config(state)
        model = model_from_checkpoint(state, use_ema=not raw_weights)
        objects = training_objects(config)
        calib_images = _calibration_images(calib, calib_count)
    except INPUT_ERRORS as exc:
        raise CommandError(str(exc)) from None
    fp32 = Path(out_path) if out_path else Path(checkpoint).with_name(f"{config.name}.onnx")
    int8_path = fp32.with_name(fp32.stem + "_int8.onnx")
    for path in [fp32] + ([int8_path] if int8 else []):
        check_output(path, force)
    training = {
        "config": config.name,
        "network": config.network,
        "size": config.size,
        "backbone": config.network_config().backbone,
        "loss": config.loss.kind,
        "epochs_trained": state["epoch"] + (0 if state.get("epoch_step") else 1),
        "processes": state.get("world_size", 1),
        "data": [_data_name(s) for s in config.data.train],
        "checkpoint": Path(checkpoint).name,
        "weights": "raw" if raw_weights else "ema",
        "input_size": list(config.input_size),
        "crop_size": None if config.crop_size is None else list(config.crop_size),
    }
    if "averaged_from" in state:  # a ``bislim6d average`` of these runs' configs
        training["averaged_from"] = list(state["averaged_from"])
    if input_size is not None:
        config = dataclasses.replace(config, input_size=input_size)
    try:
        spec = model_spec(config, objects, model.strides, default_camera(config), training)
        images = _parity_inputs(spec, calib_images)
    except INPUT_ERRORS as exc:
        raise CommandError(str(exc)) from None
    stages = ["ONNX export", "parity check"] + (["INT8 quantization"] if int8 else [])
    with tqdm(total=len(stages), desc="export", unit="stage", disable=None, leave=False) as bar:
        bar.set_postfix_str(stages[0])
        _write(export_onnx, model, spec, fp32)
        bar.update()
        bar.set_postfix_str(stages[1])
        report = compare_outputs(run_torch(model, images), run_onnx(fp32, images), spec)
        bar.update()
        bar.write(f"wrote {fp32}  parity torch vs onnxruntime: {_fmt(report)}")
        if report["max_keypoint_diff_px"] > 0.05:
            raise CommandError(f"{fp32}: keypoints differ by more than 0.05 px from torch")
        if int8:
            from .quantize import quantize_int8

            bar.set_postfix_str(stages[2])
            try:
                record = _write(
                    lambda: quantize_int8(
                        fp32,
                        int8_path,
                        Path(calib),
                        calib_count,
                        method=calib_method,
                        keep_fp32=keep_fp32,
                    )
                )
            except ValueError as exc:  # a calibration or prefix the model does not allow
                raise CommandError(str(exc)) from None
            int8_report = compare_outputs(run_onnx(fp32, images), run_onnx(int8_path, images), spec)
            bar.update()
            kept = len(record["fp32_convs"])
            bar.write(
                f"wrote {int8_path}  ({record['quantized_convs']} convs INT8, {kept} kept "
                f"fp32)  INT8 vs fp32: {_fmt(int8_report)}"
            )


def _data_name(source: DataSource) -> str:
    """A training source as its dataset's folder name, split and split file (no host paths)."""
    name = Path(source.root).name
    if source.split:
        name += f"/{source.split}"
    if source.split_file:
        name += f" ({Path(source.split_file).name})"
    return name


def _write(write: Callable[..., T], *args: object) -> T:
    """Call a function that writes a file; a failed write (a full disk, ...) becomes one line."""
    try:
        return write(*args)
    except OSError as exc:
        raise CommandError(
            f"{exc.filename or 'output'}: cannot write ({exc.strerror or exc})"
        ) from None


@click.command()
@click.argument("checkpoints", nargs=-1, required=True, type=click.Path(dir_okay=False))
@click.option(
    "--out",
    "out_path",
    required=True,
    type=click.Path(dir_okay=False),
    help="Where to write the averaged checkpoint (.pt).",
)
@click.option(
    "--bn-batches",
    type=click.IntRange(min=0),
    default=0,
    show_default=True,
    help="Re-estimate the average's BatchNorm statistics on this many training batches "
    "(the first checkpoint's data, which must be on disk); 0 averages them too.",
)
@click.option("--force", is_flag=True, help="Overwrite an existing output file.")
def average(checkpoints: tuple[str, ...], out_path: str, bn_batches: int, force: bool) -> None:
    """Average the EMA weights of CHECKPOINTS (runs fine-tuned from one model) into one.

    The result is exported like any checkpoint (``bislim6d export OUT``); it keeps the
    first checkpoint's config and cannot be resumed.
    """
    from .batchnorm import reestimate_checkpoint_batchnorm
    from .checkpoint import average_checkpoints, load_checkpoint, save_checkpoint

    out = Path(out_path)
    check_output(out, force)
    try:
        states = [load_checkpoint(path) for path in checkpoints]
        averaged = average_checkpoints(states, list(checkpoints))
        if bn_batches:
            averaged = reestimate_checkpoint_batchnorm(averaged, bn_batches)
    except INPUT_ERRORS as exc:
        raise CommandError(str(exc)) from None
    _write(save_checkpoint, averaged, out)
    statistics = f"; BatchNorm statistics from {bn_batches} batches" if bn_batches else ""
    click.echo(f"wrote {out}  (mean of {len(states)} checkpoints' EMA weights{statistics})")


class ThresholdType(Probability):
    """A score threshold from 0 to 1 (the runtime's ``--conf`` type), or ``none``."""

    name = "FLOAT 0..1|none"

    def convert(self, value, param, ctx) -> float | None:
        if isinstance(value, str) and value.lower() == "none":
            return None
        try:
            return super().convert(value, param, ctx)
        except click.BadParameter:
            self.fail(f"{value!r} is not a number from 0 to 1 or 'none'", param, ctx)


@click.command()
@click.argument("model", type=click.Path(exists=True, dir_okay=False, path_type=Path))
@click.argument("conf", type=ThresholdType())
@click.option(
    "--max-per-class", type=click.IntRange(0), default=None, metavar="N",
    help="Also store the most detections of each class MODEL keeps per image (1 for "
    "datasets with one instance per object, like LM-O); 0 removes the limit "
    "[default: MODEL's stays].",
)  # fmt: skip
@click.option(
    "--refine", type=click.Choice(REFINEMENTS), default=None,
    help="Also store the pose refinement MODEL runs with (region needs MODEL.contours.npz "
    "beside it wherever it runs: bislim6d contours); none removes it [default: MODEL's "
    "stays].",
)  # fmt: skip
@click.option(
    "--out",
    type=click.Path(dir_okay=False, path_type=Path),
    help="Write the model here instead of replacing MODEL.",
)
@click.option("--force", is_flag=True, help="Overwrite an existing --out file.")
def threshold(
    model: Path,
    conf: float | None,
    max_per_class: int | None,
    refine: str | None,
    out: Path | None,
    force: bool,
) -> None:
    """Set the score threshold MODEL runs at when --conf is not given.

    CONF is stored in MODEL's metadata (conf_threshold, docs/model_format.md); predict,
    eval, benchmark and PoseEstimator use it unless told otherwise; 'none' removes it
    (0.25 again). Choose it on scenes like the ones the model will see, e.g. with
    benchmarks/false_detections.py. --max-per-class and --refine are stored the same way
    (max_per_class, refine) and used when --max-per-class or --refine is not given to
    those. MODEL is replaced atomically unless --out is given.
    """
    from .onnx_export import set_run_defaults

    target = out or model
    if out is not None:
        check_output(out, force)
    changes = {"conf_threshold": conf}
    if max_per_class is not None:
        changes["max_per_class"] = max_per_class or None
    if refine is not None:
        changes["refine"] = None if refine == "none" else refine
    try:
        spec = set_run_defaults(model, target, **changes)
    except INPUT_ERRORS as exc:
        raise CommandError(str(exc)) from None
    limit = "no limit" if spec.max_per_class is None else f"at most {spec.max_per_class}"
    click.echo(
        f"{target}: conf_threshold {spec.default_conf:g}"
        + (" (default)" if conf is None else "")
        + f", {limit} per class, refine {spec.refine or 'none'}"
    )


def _fmt(report: dict) -> str:
    return (
        f"keypoints max {report['max_keypoint_diff_px']:.4f} px, mean "
        f"{report['mean_keypoint_diff_px']:.4f} px over {report['predictors_compared']} "
        f"predictors; confidence max {report['max_confidence_diff']:.4f}"
    )
