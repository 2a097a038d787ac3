"""``bislim6d new-config RENDERS OUT.yaml``: a starter training config for your objects.

From what ``bislim6d synth`` wrote into RENDERS (``models/models_info.json`` for the
object ids, ``camera.json`` for the image size, ``synth_settings.json`` for the
background photos) it writes a commented YAML config that ``bislim6d train`` runs as it
is: BiSlim-6D n on the ImageNet-pretrained EfficientNet-Lite0 backbone with direct pose
channels, trained on native-scale windows, the renders mixed half and half with real
frames where given. Every value is the one of the LM-O recipe's first stage
(``configs/lmo_lite0_n.yaml``), which the file names; the config is then the user's to
edit. It is checked by loading it as ``train`` does before anything is written.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import click

from bislim6d.runtime.bop import read_json, read_models_info
from bislim6d.runtime.errors import Bislim6dError
from bislim6d.runtime.results import write_text_atomic

from .cli import CommandError, check_output, parse_input_size

#: Longest side of the network input (px) chosen for larger images (they are letterboxed
#: down); 640 keeps 640x480 frames at their own scale, as the shipped models run them.
MAX_INPUT_SIDE = 640
#: (H, W) of the training windows (at the input's scale) when the input is larger.
CROP_SIZE = (320, 320)
#: Backbones the starter config may name (the pretrained one is the recipe's).
BACKBONES = ("efficientnet-lite0", "cspdarknet")
#: Those of them that start from ImageNet weights.
PRETRAINED = ("efficientnet-lite0",)


@dataclass(frozen=True)
class RealFrames:
    """Real annotated frames (a BOP dataset) to train or validate on.

    Attributes:
        root: the dataset folder.
        split_file: a SCENE/IMAGE_ID list selecting frames, or None for all.
    """

    root: Path
    split_file: Path | None = None


def input_size(width: int, height: int, max_side: int = MAX_INPUT_SIDE) -> tuple[int, int]:
    """(H, W) network input for images of ``width`` x ``height`` px: the image at scale 1
    (smaller when its longer side is over ``max_side``), each side rounded up to a
    multiple of 32."""
    scale = min(1.0, max_side / max(width, height))
    return tuple(32 * math.ceil(side * scale / 32) for side in (height, width))


def _image_size(renders: Path) -> tuple[int, int]:
    """(width, height) px of the renders, from camera.json (else synth_settings.json)."""
    camera = read_json(renders / "camera.json") if (renders / "camera.json").is_file() else {}
    if isinstance(camera, dict) and {"width", "height"} <= camera.keys():
        return int(camera["width"]), int(camera["height"])
    settings = _synth_settings(renders)
    if "size" in settings:
        width, height = settings["size"]
        return int(width), int(height)
    raise Bislim6dError(
        f"{renders}: no image size (camera.json has no width/height and there is no "
        "synth_settings.json): is it a bislim6d synth output?"
    )


def _synth_settings(renders: Path) -> dict:
    path = renders / "synth_settings.json"
    settings = read_json(path) if path.is_file() else {}
    return settings if isinstance(settings, dict) else {}


def _backgrounds_folder(renders: Path) -> Path | None:
    """The folder of the photos synth rendered with, where it still exists."""
    photos = _synth_settings(renders).get("backgrounds") or []
    folders = {Path(p).parent for p in photos if isinstance(p, str)}
    folder = folders.pop() if len(folders) == 1 else None
    return folder if folder is not None and folder.is_dir() else None


def _relative(path: Path, base: Path) -> str:
    """``path`` as the config names it: relative to ``base`` (the config's folder, which
    train resolves it against) where the two share a folder below the root, else absolute."""
    path, base = path.resolve(), base.resolve()
    if os.path.commonpath([path, base]) == path.anchor:
        return path.as_posix()
    return Path(os.path.relpath(path, base)).as_posix()


def _source(root: Path, base: Path, weight: float | None, split_file: Path | None) -> str:
    """One data source as a YAML flow mapping."""
    fields = {"root": _relative(root, base)}
    if split_file is not None:
        fields["split_file"] = _relative(split_file, base)
    if weight is not None:
        fields["weight"] = weight
    return "{" + ", ".join(f"{k}: {json.dumps(v)}" for k, v in fields.items()) + "}"


def starter_config(
    renders: Path,
    config_path: Path,
    real: RealFrames | None = None,
    val: RealFrames | None = None,
    names: list[str] | None = None,
    backbone: str = BACKBONES[0],
    size: tuple[int, int] | None = None,
) -> str:
    """The YAML text of a starter config at ``config_path`` (paths in it are relative to
    its folder) for the renders in ``renders``.

    Args:
        renders: a ``bislim6d synth`` output folder.
        config_path: where the config will be written.
        real: real frames trained on beside the renders (weight 0.5 each), or None.
        val: frames validated on while training, or None (no validation).
        names: class names in object-id order, or None for the names synth recorded
            (a single mesh file's name) or else ``obj_000001``-style names.
        backbone: one of ``BACKBONES``.
        size: (H, W) network input, or None for ``input_size`` of the renders.

    Raises:
        Bislim6dError: naming the file, for renders without models_info.json or image
            size, or a names list of the wrong length.
    """
    obj_ids = _object_ids(renders)
    if names is not None and len(names) != len(obj_ids):
        raise Bislim6dError(
            f"{len(names)} names for the {len(obj_ids)} objects of {renders}/models (ids {obj_ids})"
        )
    lines = [
        f"# Starter config for {renders.name}, written by `bislim6d new-config`.",
        "# The values are the LM-O recipe's first stage (configs/lmo_lite0_n.yaml) with the",
        "# direct pose channels on; edit freely. Next:",
        f"#   bislim6d train {config_path.name} --preview 16   # look at the augmented samples",
        f"#   bislim6d train {config_path.name}",
        "#   bislim6d export runs/train/NAME/last.pt --int8 --calib REAL_IMAGES/",
        f"name: {json.dumps(config_path.stem)}",
        *_network_lines(backbone, size or input_size(*_image_size(renders))),
        f"class_names: {json.dumps(names or _mesh_names(renders, obj_ids))}",
        f"obj_ids: {json.dumps(obj_ids)}",
        *_data_lines(renders, config_path.parent, real, val),
        "augment: {rotation_deg: 15, tilt_deg: 8, scale: [0.75, 1.35], shift: 0.15}",
        "loss: {kind: ploss}",
        *_schedule_lines(backbone, validated=val is not None),
        "out: runs/train",
    ]
    return "\n".join(lines) + "\n"


def _object_ids(renders: Path) -> list[int]:
    """The BOP object ids of ``renders/models/models_info.json``, sorted."""
    if not (renders / "models" / "models_info.json").is_file():
        raise Bislim6dError(
            f"{renders}: no models/models_info.json: expected a bislim6d synth output (or a "
            "BOP dataset with its models/ folder)"
        )
    return sorted(read_models_info(renders / "models"))


def _mesh_names(renders: Path, obj_ids: list[int]) -> list[str]:
    """Class names from models_info.json: the ``name`` synth records for a single mesh
    file, else ``obj_000001``-style."""
    info = read_json(renders / "models" / "models_info.json")
    named = [info.get(str(o), {}).get("name") for o in obj_ids]
    if all(isinstance(n, str) and n for n in named) and len(set(named)) == len(named):
        return named
    return [f"obj_{o:06d}" for o in obj_ids]


def _network_lines(backbone: str, size: tuple[int, int]) -> list[str]:
    """The network's keys for ``backbone`` at input ``size`` (H, W) px."""
    height, width = size
    crop = CROP_SIZE if height > CROP_SIZE[0] and width > CROP_SIZE[1] else None
    pretrained = (
        "   # ImageNet weights from the installed package" if backbone in PRETRAINED else ""
    )
    windows = "   # training windows at the input's scale, around a random object"
    return [
        "network: bislim",
        "size: n",
        f"backbone: {backbone}{pretrained}",
        f"input_size: [{height}, {width}]   # (H, W), multiples of 32; images are letterboxed",
        f"crop_size: {json.dumps(list(crop)) + windows if crop else 'null'}",
        "direct_pose: true   # rotation and depth channels; the runtime fuses them with PnP",
    ]


def _data_lines(
    renders: Path, base: Path, real: RealFrames | None, val: RealFrames | None
) -> list[str]:
    """The ``data`` section, paths as seen from ``base`` (the config's folder)."""
    weight = 0.5 if real is not None else None
    lines = ["data:", "  train:", f"    - {_source(renders, base, weight, None)}"]
    if real is not None:
        lines.append(f"    - {_source(real.root, base, weight, real.split_file)}")
    if val is not None:
        lines.append(f"  val: {_source(val.root, base, None, val.split_file)}")
    occluders = _backgrounds_folder(renders)
    if occluders is not None:
        where = json.dumps(_relative(occluders, base))
        lines.append(f"  occluders: {where}   # photos cut into occluders")
    return [*lines, "  min_visib: 0.1"]


def _schedule_lines(backbone: str, validated: bool) -> list[str]:
    """The ``schedule`` section of the recipe's first stage."""
    freeze = "  freeze_blocks: 6   # the backbone's stem and first 6 blocks"
    return [
        "schedule:",
        "  epochs: 56   # the LM-O recipe's first stage: 129.7 CPU minutes (models/README.md)",
        "  epoch_size: 512",
        "  batch_size: 8",
        "  optimizer: adamw",
        "  lr: 0.001",
        *([freeze] if backbone in PRETRAINED else []),
        "  warmup_epochs: 1",
        "  ema_decay: 0.999",
        f"  val_every: {4 if validated else 1}",
    ]


def _names(ctx, param, value: str | None) -> list[str] | None:
    if value is None:
        return None
    names = [n.strip() for n in value.split(",")]
    if not all(names):
        raise click.BadParameter(f"{value!r}: expected comma-separated names, e.g. ape,can")
    if len(set(names)) < len(names):
        raise click.BadParameter(f"{value!r}: each object needs its own name")
    return names


def _frames_options(name: str, purpose: str) -> Callable:
    """--NAME DIR (a BOP dataset of real annotated frames) and --NAME-split-file FILE."""

    def decorate(command: Callable) -> Callable:
        command = click.option(
            f"--{name}-split-file",
            type=click.Path(exists=True, dir_okay=False, path_type=Path),
            help=f"SCENE/IMAGE_ID lines selecting the --{name} frames.",
        )(command)
        return click.option(
            f"--{name}",
            type=click.Path(exists=True, file_okay=False, path_type=Path),
            help=f"A BOP dataset of real annotated frames {purpose}.",
        )(command)

    return decorate


@click.command("new-config")
@click.argument("renders", type=click.Path(exists=True, file_okay=False, path_type=Path))
@click.argument("config_path", metavar="OUT.yaml", type=click.Path(path_type=Path))
@_frames_options("real", "to train on beside the renders")
@_frames_options("val", "to validate on while training (default: none)")
@click.option("--names", callback=_names, help="Class names in object-id order, comma-separated.")
@click.option(
    "--backbone",
    type=click.Choice(BACKBONES),
    default=BACKBONES[0],
    show_default=True,
    help="efficientnet-lite0: ImageNet weights (needs bislim6d[train]); cspdarknet: from scratch.",
)
@click.option(
    "--input-size",
    "size",
    metavar="HxW",
    callback=parse_input_size,
    help="Network input [default: the renders' size, longer side at most 640].",
)
@click.option("--force", is_flag=True, help="Overwrite an existing OUT.yaml.")
def new_config(renders, config_path, real, real_split_file, val, val_split_file, names,
               backbone, size, force) -> None:  # fmt: skip
    """Write a starter training config for the objects rendered in RENDERS (a bislim6d
    synth output) to OUT.yaml, checked by loading it as `bislim6d train` does."""
    for flag, given, needs in (("--real-split-file", real_split_file, real),
                               ("--val-split-file", val_split_file, val)):  # fmt: skip
        if given is not None and needs is None:
            raise click.UsageError(f"{flag} needs {flag.split('-split')[0]}")
    check_output(config_path, force)
    try:
        text = starter_config(
            renders, config_path,
            RealFrames(real, real_split_file) if real else None,
            RealFrames(val, val_split_file) if val else None,
            names, backbone, size,
        )  # fmt: skip
        _check_loads(text, config_path)
    except (ValueError, OSError, Bislim6dError) as exc:
        raise CommandError(str(exc)) from None
    write_text_atomic(config_path, text)
    click.echo(f"Wrote {config_path}; train it with: bislim6d train {config_path}")


def _check_loads(text: str, config_path: Path) -> None:
    """Load ``text`` from a scratch file beside ``config_path`` (its relative paths
    resolve the same), raising what ``train`` would."""
    from .config import load_config  # imports torch: only when the command runs

    probe = config_path.with_name(f".{config_path.name}.check.yaml")
    try:
        probe.write_text(text, encoding="utf-8")
        load_config(probe)
    finally:
        probe.unlink(missing_ok=True)
