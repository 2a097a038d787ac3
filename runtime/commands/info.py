"""``bislim6d info MODEL``: what a model is."""

from __future__ import annotations

import json

import click

from ..model import load_model, onnx_versions
from .options import MODEL_ARGUMENT


@click.command()
@MODEL_ARGUMENT
@click.option("--json", "as_json", is_flag=True, help="Print the description as JSON.")
def info(model, as_json) -> None:
    """Describe MODEL: classes, input, strides, format and direct pose channels, camera,
    training, size, opset."""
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
        "classes": [
            {"name": n, "obj_id": o, "diameter_mm": round(float(d), 3), "symmetric": s}
            for n, o, d, s in zip(
                spec.class_names, spec.obj_ids, spec.diameters, spec.symmetric, strict=True
            )
        ],
        "camera_matrix": None if spec.camera_matrix is None else spec.camera_matrix.tolist(),
        "training": spec.training,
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
