"""Loading a bislim6d ONNX model (onnxruntime or OpenVINO) and checking it against the contract."""

from __future__ import annotations

import os
from pathlib import Path

import onnxruntime as ort

from . import checks
from .contract import INPUT_NAME, OUTPUT_NAME, ModelSpec
from .errors import ModelFormatError, OptionError, first_line
from .openvino_backend import DEFAULT_PRECISION, OpenVinoSession

MAX_THREADS = 1024  # inference threads
#: Inference engines a model can run on (openvino: optional extra).
BACKENDS = ("onnxruntime", "openvino")


def session_options(threads: int | None = None) -> ort.SessionOptions:
    """CPU options: ``threads`` intra-op threads (1..MAX_THREADS, default all cores),
    sequential, ENABLE_ALL; OptionError for a bad thread count."""
    threads = checks.optional_count("threads", threads, MAX_THREADS)
    options = ort.SessionOptions()
    options.intra_op_num_threads = threads or os.cpu_count() or 1
    options.inter_op_num_threads = 1
    options.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
    options.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
    options.log_severity_level = 3
    return options


def load_model(
    path: str | Path,
    threads: int | None = None,
    backend: str = "onnxruntime",
    precision: str = DEFAULT_PRECISION,
) -> tuple[ort.InferenceSession | OpenVinoSession, ModelSpec]:
    """Open a model; raise ModelFormatError with one clear line if it is not a bislim6d model.

    Args:
        path: the ONNX file.
        threads: inference threads (1..MAX_THREADS, default all cores).
        backend: one of ``BACKENDS``; ``openvino`` needs the optional package.
        precision: OpenVINO's inference precision (``OPENVINO_PRECISIONS``); onnxruntime
            runs the graph's own precision.

    Returns:
        The session (onnxruntime's, or an ``OpenVinoSession`` with the same calls) and
        the model's metadata.
    """
    if backend not in BACKENDS:
        raise OptionError(f"unknown backend {backend!r}; choose from {BACKENDS}")
    options = session_options(threads)
    path = Path(path)
    if not path.is_file():
        raise ModelFormatError(f"{path}: model file not found")
    if backend == "openvino":
        session = OpenVinoSession(path, options.intra_op_num_threads, precision)
        metadata = session.metadata
    else:
        session = _onnxruntime_session(path, options)
        metadata = session.get_modelmeta().custom_metadata_map
    spec = ModelSpec.from_metadata(metadata, str(path))
    check_io(session, spec, str(path))
    return session, spec


def _onnxruntime_session(path: Path, options: ort.SessionOptions) -> ort.InferenceSession:
    try:
        return ort.InferenceSession(
            str(path), sess_options=options, providers=["CPUExecutionProvider"]
        )
    except Exception as exc:  # onnxruntime raises several unrelated exception types
        raise ModelFormatError(
            f"{path}: not an ONNX model onnxruntime can load ({first_line(exc)})"
        ) from None


def _shape_matches(shape: list, wanted: list[int | None]) -> bool:
    """A graph shape (ints, or names/None for symbolic dims) fits ``wanted`` (None = any)."""
    if len(shape) != len(wanted):
        return False
    return all(
        w is None or not isinstance(d, int) or d == w for d, w in zip(shape, wanted, strict=True)
    )


def check_io(session: ort.InferenceSession | OpenVinoSession, spec: ModelSpec, source: str) -> None:
    """Check the graph's input ``images`` and output ``raw`` against the metadata."""
    inputs = {i.name: i for i in session.get_inputs()}
    outputs = {o.name: o for o in session.get_outputs()}
    if INPUT_NAME not in inputs or len(inputs) != 1:
        raise ModelFormatError(
            f"{source}: expected one input named {INPUT_NAME!r}, found {sorted(inputs)}"
        )
    if OUTPUT_NAME not in outputs:
        raise ModelFormatError(
            f"{source}: no output named {OUTPUT_NAME!r} (found {sorted(outputs)})"
        )
    if inputs[INPUT_NAME].type != "tensor(float)":
        raise ModelFormatError(f"{source}: input {INPUT_NAME!r} must be float32")
    if outputs[OUTPUT_NAME].type != "tensor(float)":
        raise ModelFormatError(
            f"{source}: output {OUTPUT_NAME!r} must be float32, not {outputs[OUTPUT_NAME].type}"
        )
    H, W = spec.input_size
    want_in = [None, 3, H, W]
    shape_in = inputs[INPUT_NAME].shape
    if not _shape_matches(shape_in, want_in):
        raise ModelFormatError(
            f"{source}: input {INPUT_NAME!r} has shape {shape_in}, want (B, 3, {H}, {W})"
        )
    want_out = [None, spec.num_predictors, spec.num_channels]
    shape_out = outputs[OUTPUT_NAME].shape
    if not _shape_matches(shape_out, want_out):
        raise ModelFormatError(
            f"{source}: output {OUTPUT_NAME!r} has shape {shape_out}, "
            f"want (B, {spec.num_predictors}, {spec.num_channels}) for this metadata"
        )


def _varint(buf: bytes, pos: int) -> tuple[int, int]:
    value, shift = 0, 0
    while True:
        byte = buf[pos]
        value |= (byte & 0x7F) << shift
        pos += 1
        if byte < 0x80:
            return value, pos
        shift += 7


def _fields(buf: bytes):
    """Top-level (field number, wire type, value) of a protobuf message; values of
    length-delimited fields as bytes, varints as int (other wire types skipped)."""
    pos = 0
    while pos < len(buf):
        key, pos = _varint(buf, pos)
        number, wire = key >> 3, key & 7
        if wire == 0:
            value, pos = _varint(buf, pos)
        elif wire == 2:
            length, pos = _varint(buf, pos)
            value, pos = buf[pos : pos + length], pos + length
        elif wire in (1, 5):
            value, pos = None, pos + (8 if wire == 1 else 4)
        else:
            raise ValueError(f"unsupported protobuf wire type {wire}")
        yield number, wire, value


def onnx_versions(path: str | Path) -> dict[str, int]:
    """IR version and operator-set versions of an ONNX file, read from its protobuf.

    Returns:
        ``{"ir_version": n, "opset": n, "opset:DOMAIN": n, ...}`` (the default domain as ``opset``).
    """
    versions: dict[str, int] = {}
    for number, _, value in _fields(Path(path).read_bytes()):
        if number == 1:  # ModelProto.ir_version
            versions["ir_version"] = value
        elif number == 8:  # ModelProto.opset_import: OperatorSetIdProto {1: domain, 2: version}
            entry = {n: v for n, _, v in _fields(value)}
            domain = entry.get(1, b"").decode()
            versions["opset" if domain in ("", "ai.onnx") else f"opset:{domain}"] = entry.get(2, 0)
    return versions
