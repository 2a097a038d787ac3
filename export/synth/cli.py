"""``bislim6d synth MODELS OUT``: render a synthetic BOP training set from meshes."""

from __future__ import annotations

import json
import os
from pathlib import Path

import click
import numpy as np

from bislim6d.runtime.bop import read_json
from bislim6d.runtime.camera import load_camera
from bislim6d.runtime.errors import Bislim6dError, CameraError, DatasetError

from .backgrounds import find_backgrounds
from .objects import UNITS_MM, find_meshes, load_objects, write_models
from .pipeline import SynthJob, check_resumable, render_dataset
from .renderer import Renderer
from .scene import SceneConfig
from .tabletop import TabletopConfig
from .writer import Layout, write_json_atomic

SETTINGS_FILE = "synth_settings.json"
#: Per scene mode, the defaults of the options whose meaning depends on it.
DEFAULTS = {
    "tabletop": {"objects_per_image": "1-N", "distractors": "4-20", "distance": "600-1300"},
    "float": {"objects_per_image": "3-8", "distractors": "0-4", "distance": "350-1500"},
}


def _range(text: str, kind: type, name: str) -> tuple:
    try:
        lo, _, hi = text.partition("-")
        low, high = kind(lo), kind(hi or lo)
    except ValueError:
        raise click.BadParameter(f"expected MIN-MAX, got {text!r}", param_hint=name) from None
    if low < 0 or high < low:
        raise click.BadParameter(f"need 0 <= MIN <= MAX, got {text!r}", param_hint=name)
    return low, high


def _size(text: str | None) -> tuple[int, int] | None:
    if text is None:
        return None
    try:
        width, height = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise click.BadParameter(f"expected WxH, got {text!r}", param_hint="--size") from None
    if width < 16 or height < 16:
        raise click.BadParameter(f"image size {text} is too small", param_hint="--size")
    return width, height


def _camera(path: Path | None, size: tuple[int, int] | None) -> tuple[np.ndarray, tuple[int, int]]:
    """K (3, 3) and image size from --camera/--size (defaults: 640x480, LM-O-like focal length)."""
    if path is None:
        width, height = size or (640, 480)
        f = 0.894 * width
        return np.array([[f, 0, width / 2], [0, f, height / 2], [0, 0, 1.0]]), (width, height)
    K = load_camera(path)
    data = json.loads(path.read_text())
    stored = (
        (int(data["width"]), int(data["height"])) if "width" in data and "height" in data else None
    )
    if size and stored and size != stored:
        raise CameraError(
            f"{path}: camera is for {stored[0]}x{stored[1]} images, --size asks {size[0]}x{size[1]}"
        )
    return K, size or stored or (640, 480)


def _object_ids(text: str | None) -> list[int] | None:
    if not text:
        return None
    try:
        return [int(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise click.BadParameter(
            f"expected comma-separated ids, got {text!r}", param_hint="--objects"
        ) from None


@click.command("synth")
@click.argument("models", type=click.Path(exists=True, path_type=Path))
@click.argument("out", type=click.Path(path_type=Path))
@click.option(
    "--n",
    "n_images",
    type=click.IntRange(1),
    default=1000,
    show_default=True,
    help="Images to render.",
)
@click.option(
    "--seed", type=int, default=0, show_default=True, help="Base seed; image i uses (seed, i)."
)
@click.option("--objects", "objects_text", help="Comma-separated obj ids to use (default: all).")
@click.option(
    "--unit",
    type=click.Choice(sorted(UNITS_MM)),
    default="mm",
    show_default=True,
    help="Unit of a single mesh file (BOP models folders are mm).",
)
@click.option(
    "--camera",
    "camera_path",
    type=click.Path(exists=True, dir_okay=False, path_type=Path),
    help="Camera JSON (fx, fy, cx, cy [, width, height]) or a BOP camera.json.",
)
@click.option("--size", "size_text", help="Image size WxH (default: the camera's, else 640x480).")
@click.option(
    "--backgrounds",
    "backgrounds_dir",
    type=click.Path(path_type=Path),
    help="Folder of photos: the backgrounds, and in tabletop scenes also textures of the "
    "table, walls and distractors (default: procedural backgrounds and textures).",
)
@click.option(
    "--scene",
    "scene_mode",
    type=click.Choice(["tabletop", "float"]),
    default="tabletop",
    show_default=True,
    help="tabletop: objects resting on a textured table among distractors, shadows, "
    "camera on the upper hemisphere; float: objects floating in front of a photo (the "
    "mode of datasets rendered before tabletop existed).",
)
@click.option(
    "--objects-per-image",
    help="MIN-MAX object instances per image (default: tabletop 1-N, N the number of "
    "objects, each at most once while there are enough; float 3-8).",
)
@click.option(
    "--distractors",
    help="MIN-MAX distractors per image (default: tabletop 4-20, float 0-4).",
)
@click.option(
    "--distance",
    help="MIN-MAX mm: tabletop, camera distance from the point it looks at (default "
    "600-1300); float, object distance (default 350-1500).",
)
@click.option(
    "--elevation",
    help="tabletop: MIN-MAX camera elevation above the table, degrees (default 10-85).",
)
@click.option(
    "--distractor-meshes",
    "distractor_dir",
    type=click.Path(path_type=Path),
    help="tabletop: folder of extra distractor meshes (.ply, mm) to stand on the table.",
)
@click.option(
    "--workers", type=click.IntRange(1), default=None, help="Render processes (default: CPU count)."
)
@click.option(
    "--format",
    "fmt",
    type=click.Choice(["jpg", "png"]),
    default="jpg",
    show_default=True,
    help="Colour image format (masks are 1-bit PNGs).",
)
@click.option(
    "--scene-size",
    type=click.IntRange(1),
    help="Images per scene folder (resumable chunk) [default: 1000; with --sequence, its FRAMES].",
)
@click.option(
    "--sequence",
    "sequence_frames",
    type=click.IntRange(2),
    metavar="FRAMES",
    help="tabletop: render sequences of FRAMES frames, one per scene folder, like videos "
    "of a still scene: the camera moves smoothly around it (for tracking and video "
    "tests).",
)
@click.option("--split", default="train_pbr", show_default=True, help="Split folder name.")
@click.option("--quiet", is_flag=True, help="No progress bar.")
def synth(
    models,
    out,
    n_images,
    seed,
    objects_text,
    unit,
    camera_path,
    size_text,
    backgrounds_dir,
    scene_mode,
    objects_per_image,
    distractors,
    distance,
    elevation,
    distractor_dir,
    workers,
    fmt,
    scene_size,
    sequence_frames,
    split,
    quiet,
) -> None:
    """Render a synthetic BOP dataset of MODELS (a BOP models/ folder or one .ply) into OUT.

    Rerunning the same command resumes: finished images and scenes are kept.
    """
    K, size = _camera(camera_path, _size(size_text))
    objects = load_objects(models, unit, _object_ids(objects_text))
    defaults = DEFAULTS[scene_mode]
    per_image_text = (objects_per_image or defaults["objects_per_image"]).replace(
        "N", str(len(objects))
    )
    per_image = _range(per_image_text, int, "--objects-per-image")
    if per_image[1] < 1:
        raise click.BadParameter(
            "need at least one object per image", param_hint="--objects-per-image"
        )
    counts = {
        "objects_per_image": per_image,
        "distractors": _range(distractors or defaults["distractors"], int, "--distractors"),
        "distance_mm": _range(distance or defaults["distance"], float, "--distance"),
    }
    if counts["distance_mm"][0] < 50:
        raise click.BadParameter(
            "objects closer than 50 mm cannot be rendered", param_hint="--distance"
        )
    if scene_mode == "tabletop":
        scene = _tabletop_config(counts, elevation, distractor_dir)
    else:
        tabletop_only = (
            ("--elevation", elevation),
            ("--distractor-meshes", distractor_dir),
            ("--sequence", sequence_frames),
        )
        for name, value in tabletop_only:
            if value is not None:
                raise click.BadParameter("only with --scene tabletop", param_hint=name)
        scene = SceneConfig(**counts)
    backgrounds = find_backgrounds(backgrounds_dir) if backgrounds_dir else []
    layout = Layout(out, split, _scene_size(scene_size, sequence_frames), fmt)
    job = SynthJob(
        K.tolist(), size, seed, scene, tuple(str(p.resolve()) for p in backgrounds), layout,
        sequence_frames is not None,
    )  # fmt: skip
    settings = {"n": n_images, "objects": [o.obj_id for o in objects], **job.settings()}
    _check_renderer(size)
    _prepare(out, settings)
    write_models(objects, Path(models), out / "models")
    fx, fy, cx, cy = K[0, 0], K[1, 1], K[0, 2], K[1, 2]
    camera = {
        "cx": cx,
        "cy": cy,
        "depth_scale": 1.0,
        "fx": fx,
        "fy": fy,
        "height": size[1],
        "width": size[0],
    }
    write_json_atomic(out / "camera.json", camera)
    count = render_dataset(
        job, objects, n_images, workers or os.cpu_count() or 1, progress=not quiet
    )
    click.echo(f"{out}: {n_images} images ({count} rendered now) of objects {settings['objects']}")


def _scene_size(scene_size: int | None, sequence_frames: int | None) -> int:
    """Images per scene folder: --scene-size, else a sequence's length, else 1000."""
    if sequence_frames and scene_size and scene_size != sequence_frames:
        raise click.BadParameter(
            f"a sequence fills one scene folder: --scene-size {scene_size} differs from "
            f"--sequence {sequence_frames} (leave --scene-size out)",
            param_hint="--scene-size",
        )
    return sequence_frames or scene_size or 1000


def _tabletop_config(counts: dict, elevation: str | None, meshes: Path | None) -> TabletopConfig:
    """The TabletopConfig of the parsed counts and the tabletop-only options."""
    low, high = _range(elevation or "10-85", float, "--elevation")
    if high > 90:
        raise click.BadParameter(
            f"elevation above 90 degrees: {elevation}", param_hint="--elevation"
        )
    paths = tuple(str(p.resolve()) for p in find_meshes(meshes)) if meshes else ()
    return TabletopConfig(**counts, elevation_deg=(low, high), distractor_meshes=paths)


def _prepare(out: Path, settings: dict) -> None:
    """Create OUT, or check that an existing OUT was rendered with the same settings."""
    settings_path = out / SETTINGS_FILE
    if out.exists() and any(out.iterdir()) and not settings_path.is_file():
        raise DatasetError(
            f"{out}: folder exists and is not a synth output; choose an empty or new folder"
        )
    check_resumable(settings_path, settings, read_json)
    out.mkdir(parents=True, exist_ok=True)
    write_json_atomic(settings_path, settings)


def _check_renderer(size: tuple[int, int]) -> None:
    """Make and free one renderer here, so that a machine that cannot render fails at once
    with one line, before any output is written or any worker process is started."""
    try:
        Renderer(*size).release()
    except ImportError as exc:
        raise Bislim6dError(
            f"bislim6d synth needs {exc.name or 'moderngl'}, which is missing: "
            'pip install "bislim6d[train]"'
        ) from None
