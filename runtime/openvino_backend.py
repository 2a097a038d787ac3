"""OpenVINO inference of a bislim6d ONNX model (optional: ``pip install "bislim6d[openvino]"``).

``OpenVinoSession`` offers the part of an onnxruntime ``InferenceSession`` the runtime
uses (``get_inputs``, ``get_outputs``, ``run``), so that model checks and the estimator
work the same on either backend. The model's metadata is read from OpenVINO's copy of
the ONNX ``metadata_props``; onnxruntime is not involved.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import ModelFormatError, OptionError, first_line

#: Inference precision hints: ``auto`` leaves the choice to OpenVINO (bf16 where the CPU
#: has bf16 units, AMX or AVX512-BF16; f32 on the others); f32 everywhere; bf16 where the
#: CPU has bf16 units, otherwise OpenVINO runs f32 anyway. On a 2-core Xeon with AMX, bf16
#: ran the shipped nano 1.6x faster than f32 and scored 42.5 against 42.7% ADD(-S) on LM-O
#: val_blocks; on a 2-core AMD EPYC with AVX512-BF16 (no AMX) it ran the shipped Lite0
#: fp32 file 1.5x faster than onnxruntime, and the recipe's fp32 file scored 21.6 against
#: 22.1% (benchmarks/results/backends.md), so ``auto`` is the default.
OPENVINO_PRECISIONS = ("auto", "f32", "bf16")
DEFAULT_PRECISION = "auto"
INSTALL_HINT = 'the openvino backend needs OpenVINO: pip install "bislim6d[openvino]"'


@dataclass(frozen=True)
class GraphPort:
    """A graph input or output as onnxruntime describes one: name, type, shape
    (ints, None for dynamic dimensions)."""

    name: str
    type: str
    shape: list


def _openvino():
    try:
        import openvino
    except ImportError:
        raise OptionError(INSTALL_HINT) from None
    return openvino


def openvino_available() -> bool:
    """Whether the openvino package can be imported."""
    try:
        _openvino()
    except OptionError:
        return False
    return True


class OpenVinoSession:
    """A model compiled for OpenVINO's CPU plugin.

    Args:
        path: the ONNX model.
        threads: inference threads.
        precision: one of ``OPENVINO_PRECISIONS``; the ``precision`` attribute holds the
            one the compiled model runs (``auto`` resolved: ``f32`` or ``bf16``).

    Raises:
        OptionError: OpenVINO is not installed, or an unknown precision.
        ModelFormatError: OpenVINO cannot read or compile the file.
    """

    def __init__(self, path: str | Path, threads: int, precision: str = DEFAULT_PRECISION) -> None:
        if precision not in OPENVINO_PRECISIONS:
            raise OptionError(
                f"unknown OpenVINO precision {precision!r}; choose from {OPENVINO_PRECISIONS}"
            )
        ov = _openvino()
        self.path = Path(path)
        core = ov.Core()
        try:
            model = core.read_model(str(path))
            config = {"INFERENCE_NUM_THREADS": threads, "PERFORMANCE_HINT": "LATENCY"}
            if precision != "auto":
                config["INFERENCE_PRECISION_HINT"] = precision
            self.compiled = core.compile_model(model, "CPU", config)
        except Exception as exc:  # OpenVINO raises RuntimeError and others
            raise ModelFormatError(
                f"{path}: OpenVINO cannot load this model ({first_line(exc)})"
            ) from None
        # what the compiled model runs: OpenVINO's type name, "f32" or "bf16"
        self.precision = self.compiled.get_property("INFERENCE_PRECISION_HINT").get_type_name()
        self.metadata = _metadata(model)
        self._inputs = [_port(p, ov) for p in model.inputs]
        self._outputs = [_port(p, ov) for p in model.outputs]
        self.threads = threads
        self._local = threading.local()

    def get_inputs(self) -> list[GraphPort]:
        return self._inputs

    def get_outputs(self) -> list[GraphPort]:
        return self._outputs

    def run(self, output_names: list[str] | None, feeds: dict[str, np.ndarray]) -> list:
        """Outputs (fresh arrays) by name for ``feeds``; one infer request per thread."""
        request = getattr(self._local, "request", None)
        if request is None:
            request = self._local.request = self.compiled.create_infer_request()
        results = request.infer(feeds)
        names = output_names or [o.name for o in self._outputs]
        return [np.array(results[self.compiled.output(name)]) for name in names]


def _metadata(model) -> dict[str, str]:
    """The ONNX metadata_props OpenVINO kept in the model's run-time info."""
    info = model.get_rt_info()
    if "framework" not in info:
        return {}
    return {key: value.astype(str) for key, value in info["framework"].items()}


def _port(port, ov) -> GraphPort:
    element_type = port.get_element_type()
    element = "tensor(float)" if element_type == ov.Type.f32 else str(element_type)
    shape = [d.get_length() if d.is_static else None for d in port.get_partial_shape()]
    return GraphPort(port.get_any_name(), element, shape)
