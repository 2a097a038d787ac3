"""``bislim6d contours MODEL MODELS_DIR``: the contour sidecar that ``--refine region`` reads."""

from __future__ import annotations

from functools import partial
from pathlib import Path

import click

from ..bop import read_models_info
from ..contours import build_contour_model, contour_sidecar_path, save_contour_models
from ..display import shown
from ..errors import Bislim6dError
from ..model import load_model
from .console import progress
from .options import MODEL_ARGUMENT


@click.command()
@MODEL_ARGUMENT
@click.argument("models_dir", type=click.Path(path_type=Path))
@click.option("--views", default=1000, show_default=True, type=click.IntRange(20),
              help="Viewpoints per object, spread evenly over the sphere.")  # fmt: skip
@click.option("--points", default=100, show_default=True, type=click.IntRange(8),
              help="Contour points per viewpoint.")  # fmt: skip
def contours(model, models_dir, views, points) -> None:
    """Build MODEL.contours.npz beside MODEL, for `--refine region`.

    For each of MODEL's objects, the outline of its silhouette seen from VIEWS viewpoints,
    POINTS points each with their 3D positions and normals, drawn from the meshes of
    MODELS_DIR (a BOP models/ folder: models_info.json and obj_XXXXXX.ply, in mm).
    Format: docs/model_format.md, "Contour sidecar".
    """
    spec = load_model(model, threads=1)[1]
    if not models_dir.is_dir():
        raise Bislim6dError(
            f"{shown(models_dir)}: not a folder; MODELS_DIR is a BOP models/ folder "
            "(models_info.json and obj_XXXXXX.ply), e.g. OUT/models of the `bislim6d synth` "
            "run that made the training renders"
        )
    objects = read_models_info(models_dir)
    lacking = [o for o in spec.obj_ids if o not in objects or objects[o].mesh_path is None]
    if lacking:
        raise Bislim6dError(f"{shown(models_dir)}: no mesh of object(s) {lacking} of {model}")
    built, diameters = {}, {}
    for obj_id, name, diameter in zip(spec.obj_ids, spec.class_names, spec.diameters, strict=True):
        found = objects[obj_id]
        if abs(found.diameter - diameter) > 0.01 * diameter:
            raise Bislim6dError(
                f"{shown(models_dir)}: object {obj_id} has diameter {found.diameter:.1f} mm, "
                f"{diameter:.1f} mm in {model}: not the meshes it was trained on"
            )
        bar = partial(progress, desc=name, unit="view")
        try:
            built[obj_id] = build_contour_model(found.mesh, found.diameter, views, points, bar)
        except ValueError as exc:
            raise Bislim6dError(f"{shown(found.mesh_path)}: {exc}") from None
        diameters[obj_id] = found.diameter
    out = contour_sidecar_path(model)
    save_contour_models(out, built, diameters)
    click.echo(f"{out}: {len(built)} objects, {views} views x {points} contour points")
