"""``bislim6d info MODEL``: what a model is."""

from __future__ import annotations

import json

import click

from ..contours import contour_sidecar_path, load_contour_models
from ..errors import ModelFormatError
from ..model import load_model, onnx_versions
from .options import MODEL_ARGUMENT


@click.command()
@MODEL_ARGUMENT
@click.option("--json", "as_json", is_flag=True, help="Print the description as JSON.")
def info(model, as_json) -> None:
    """Describe MODEL: classes, input, strides, format and direct pose channels, the score
    threshold, detection limit and refinement used when none is given, camera, training,
    size, opset, and its contour file for --refine region (checked)."""
    session, spec = load_model(model, threads=1)
    description = {
        "file": str(model),
        "size_mb": round(model.stat().st_size / 2**20, 3),
        **onnx_versions(model),
        "input": {i.name: i.shape for i in session.get_inputs()},
        "outputs": {o.name: o.shape for o in session.get_outputs()},
        "input_size": list(spec.input_size),
        "strides": spec.strides,
        "anchors": spec.anchors,
        "pad_value": spec.pad_value,
        "format": spec.format_version,
        "direct_pose": spec.direct_pose,
        "conf_threshold": spec.default_conf,
        "max_per_class": spec.max_per_class,
        "refine": spec.refine or "none",
        "classes": [
            {"name": n, "obj_id": o, "diameter_mm": round(float(d), 3), "symmetric": s}
            for n, o, d, s in zip(
                spec.class_names, spec.obj_ids, spec.diameters, spec.symmetric, strict=True
            )
        ],
        "camera_matrix": None if spec.camera_matrix is None else spec.camera_matrix.tolist(),
        "training": spec.training,
        "contours": _contours(model, spec),
    }
    if as_json:
        click.echo(json.dumps(description, indent=1))
        return
    for key, value in description.items():
        if key == "classes":
            click.echo(f"classes ({len(value)}):")
            for c in value:
                sym = ", symmetric" if c["symmetric"] else ""
                click.echo(f"  {c['name']} (obj {c['obj_id']}, {c['diameter_mm']} mm{sym})")
        else:
            click.echo(f"{key}: {json.dumps(value) if isinstance(value, (dict, list)) else value}")


def _contours(model, spec) -> str:
    """What ``--refine region`` would find beside the model: the file and its size, none,
    or why it would be refused."""
    path = contour_sidecar_path(model)
    if not path.is_file():
        return f"none (--refine region needs {path.name}: bislim6d contours)"
    try:
        models = load_contour_models(path, spec.obj_ids, spec.diameters)
    except ModelFormatError as exc:
        return f"unusable: {exc}"
    views, points = next(iter(models.values())).points.shape[:2]
    objects = f"{len(models)} object" + ("" if len(models) == 1 else "s")
    return f"{path.name} ({objects}, {views} views x {points} points)"
