"""Export a trained network to a bislim6d ONNX model (the runtime's contract) and check it.

Legacy (TorchScript) exporter, opset 17, only the batch axis dynamic, Reshape targets made
constant (``onnx_shapes``), ``onnx.checker`` afterwards; every metadata entry of
``ModelSpec`` filled from the training data.
"""

from __future__ import annotations

import dataclasses
import io
from pathlib import Path

import numpy as np
import onnx
import torch

from bislim6d.runtime.bop import ObjectModel, read_camera_json, read_models_info
from bislim6d.runtime.contract import (
    CONF_CHANNEL,
    DIRECT_POSE,
    INPUT_NAME,
    NUM_KEYPOINT_CHANNELS,
    OUTPUT_NAME,
    ModelSpec,
)
from bislim6d.runtime.errors import ModelFormatError
from bislim6d.runtime.model import load_model

from .config import TrainConfig
from .decode import decode_keypoints, predictor_grid
from .nn.model import PoseNet
from .onnx_shapes import freeze_reshape_targets

OPSET = 17


def training_objects(config: TrainConfig) -> dict[int, ObjectModel]:
    """The classes' objects, read from the training datasets' models_info.json."""
    objects: dict[int, ObjectModel] = {}
    for source in config.data.train:
        objects.update(read_models_info(Path(source.root) / "models"))
    missing = [o for o in config.obj_ids if o not in objects]
    if missing:
        raise ValueError(f"objects {missing} are in no training dataset's models_info.json")
    return {o: objects[o] for o in config.obj_ids}


def default_camera(config: TrainConfig) -> np.ndarray | None:
    """K (3, 3) of the first training dataset with a camera.json, if any."""
    for source in config.data.train:
        path = Path(source.root) / "camera.json"
        if path.is_file():
            return read_camera_json(path)
    return None


def model_spec(
    config: TrainConfig,
    objects: dict[int, ObjectModel],
    strides: tuple[int, ...],
    camera: np.ndarray | None,
    training: dict,
) -> ModelSpec:
    """The metadata of a model trained with ``config`` on these objects."""
    ordered = [objects[o] for o in config.obj_ids]
    spec = ModelSpec(
        class_names=list(config.class_names),
        obj_ids=list(config.obj_ids),
        keypoints_3d=np.stack([o.keypoints for o in ordered]),
        diameters=np.array([o.diameter for o in ordered]),
        symmetric=[o.symmetric for o in ordered],
        input_size=tuple(config.input_size),
        strides=list(strides),
        anchors=config.anchors,
        camera_matrix=camera,
        training=training,
        direct_pose=DIRECT_POSE if config.network_config().num_direct else None,
    )
    spec.validate("export")
    return spec


def export_onnx(model: PoseNet, spec: ModelSpec, path: Path) -> None:
    """Write ``model`` as ONNX with ``spec``'s metadata to ``path`` (atomically), checked."""
    model = model.eval().cpu()
    H, W = spec.input_size
    buffer = io.BytesIO()
    with torch.no_grad():
        torch.onnx.export(
            model,
            (torch.zeros(1, 3, H, W),),
            buffer,
            dynamo=False,
            opset_version=OPSET,
            input_names=[INPUT_NAME],
            output_names=[OUTPUT_NAME],
            dynamic_axes={INPUT_NAME: {0: "batch"}, OUTPUT_NAME: {0: "batch"}},
        )
    proto = freeze_reshape_targets(onnx.load_from_string(buffer.getvalue()))
    _declare_output_shape(proto, spec)
    write_onnx(proto, spec, path)


def _declare_output_shape(proto: onnx.ModelProto, spec: ModelSpec) -> None:
    """State ``raw``'s static shape (batch, N, 19 + C + D); the tracer leaves N and the
    channels symbolic."""
    dims = proto.graph.output[0].type.tensor_type.shape.dim
    dims[0].dim_param = "batch"
    dims[1].dim_value = spec.num_predictors
    dims[2].dim_value = spec.num_channels


def write_onnx(proto: onnx.ModelProto, spec: ModelSpec, path: Path) -> None:
    """Set metadata, run onnx.checker, save to a temporary file and rename."""
    del proto.metadata_props[:]
    for key, value in spec.to_metadata().items():
        proto.metadata_props.add(key=key, value=value)
    proto.producer_name = "bislim6d"
    onnx.checker.check_model(proto)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    onnx.save(proto, str(tmp))
    tmp.replace(path)


def set_run_defaults(model: Path, out: Path, **fields: object) -> ModelSpec:
    """Write ``model`` to ``out`` (which may be ``model``) with the metadata ``fields``
    (``conf_threshold``, ``max_per_class``, ``refine``: the defaults it runs at; None
    removes one)
    replaced; its graph and other metadata unchanged. Returns the spec.

    Raises:
        ModelFormatError: ``model`` is not a readable bislim6d ONNX model.
    """
    try:
        proto = onnx.load(str(model))
    except Exception as exc:  # onnx raises DecodeError, OSError, ...
        raise ModelFormatError(f"{model}: not a readable ONNX model ({exc})") from None
    metadata = {p.key: p.value for p in proto.metadata_props}
    spec = dataclasses.replace(ModelSpec.from_metadata(metadata, str(model)), **fields)
    spec.validate(str(model))
    write_onnx(proto, spec, out)
    return spec


def decoded_keypoints(raw: np.ndarray, spec: ModelSpec) -> np.ndarray:
    """(B, N, 19 + C) raw -> (B, N, 9, 2) keypoints of every predictor, input px."""
    grid = predictor_grid(spec.input_size, tuple(spec.strides), spec.num_anchors, spec.anchors)
    flat = torch.from_numpy(raw.reshape(-1, raw.shape[-1])[:, :NUM_KEYPOINT_CHANNELS]).double()
    B = raw.shape[0]
    cell, stride, anchor = (
        v.double().repeat(B, *([1] * (v.ndim - 1))) for v in (grid.cell, grid.stride, grid.anchor)
    )
    return decode_keypoints(flat, cell, stride, anchor).numpy().reshape(B, -1, 9, 2)


def compare_outputs(
    ref: np.ndarray, out: np.ndarray, spec: ModelSpec, min_conf: float = 0.05
) -> dict:
    """Differences between two ``raw`` outputs (B, N, 19 + C) of the same inputs.

    Keypoints are compared over the predictors that either side scores above
    ``min_conf`` (over all predictors when none does), in input pixels.
    """
    conf_ref, conf_out = _sigmoid(ref[..., CONF_CHANNEL]), _sigmoid(out[..., CONF_CHANNEL])
    keep = (conf_ref > min_conf) | (conf_out > min_conf)
    if not keep.any():
        keep[:] = True
    kp_diff = np.linalg.norm(decoded_keypoints(ref, spec) - decoded_keypoints(out, spec), axis=-1)[
        keep
    ]
    return {
        "max_keypoint_diff_px": float(kp_diff.max()),
        "mean_keypoint_diff_px": float(kp_diff.mean()),
        "max_confidence_diff": float(np.abs(conf_ref - conf_out).max()),
        "predictors_compared": int(keep.sum()),
    }


def run_onnx(path: Path, images: np.ndarray) -> np.ndarray:
    """``raw`` of an ONNX model for inputs (B, 3, H, W) float32."""
    session, _ = load_model(path)
    return session.run([OUTPUT_NAME], {INPUT_NAME: images})[0]


def run_torch(model: PoseNet, images: np.ndarray) -> np.ndarray:
    """``raw`` of the torch model for inputs (B, 3, H, W) float32."""
    with torch.no_grad():
        return model.eval()(torch.from_numpy(images)).numpy()


def _sigmoid(x: np.ndarray) -> np.ndarray:
    return 1.0 / (1.0 + np.exp(-x))
