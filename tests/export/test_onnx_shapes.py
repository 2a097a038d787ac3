"""Frozen Reshape targets: no shape chains left, the same outputs at every batch size."""

from __future__ import annotations

import io

import numpy as np
import onnx
import onnxruntime as ort
import torch

from bislim6d.export.nn.blocks import channel_shuffle
from bislim6d.export.onnx_shapes import freeze_reshape_targets


class _Shuffles(torch.nn.Module):
    """A channel shuffle (batch first) and a reshape that folds the batch into rows."""

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        shuffled = channel_shuffle(x * 2.0)
        rows = x.reshape(-1, x.shape[-1])  # (B * C * H, W): the batch is not axis 0 alone
        return shuffled.flatten(1), rows


def _exported(module: torch.nn.Module, shape: tuple[int, ...]) -> onnx.ModelProto:
    buffer = io.BytesIO()
    torch.onnx.export(
        module,
        (torch.zeros(shape),),
        buffer,
        dynamo=False,
        opset_version=17,
        input_names=["x"],
        output_names=["shuffled", "rows"],
        dynamic_axes={"x": {0: "batch"}, "shuffled": {0: "batch"}, "rows": {0: "rows"}},
    )
    return onnx.load_from_string(buffer.getvalue())


def _run(proto: onnx.ModelProto, x: np.ndarray) -> list[np.ndarray]:
    session = ort.InferenceSession(proto.SerializeToString(), providers=["CPUExecutionProvider"])
    return session.run(None, {"x": x})


def test_frozen_graph_has_no_shape_nodes_and_the_same_outputs_at_any_batch() -> None:
    proto = _exported(_Shuffles(), (1, 4, 3, 5))
    frozen = freeze_reshape_targets(proto)
    assert "Shape" in {n.op_type for n in proto.graph.node}
    shuffle_targets = [
        n.input[1] for n in frozen.graph.node if n.op_type == "Reshape" and "rows" not in n.output
    ]
    constants = {i.name for i in frozen.graph.initializer}
    assert len(frozen.graph.node) < len(proto.graph.node)
    assert sum(t in constants for t in shuffle_targets) >= 2  # the shuffle's two reshapes
    onnx.checker.check_model(frozen)
    for batch in (1, 3):
        x = np.random.default_rng(batch).random((batch, 4, 3, 5), dtype=np.float32)
        expected = [t.numpy() for t in _Shuffles()(torch.from_numpy(x))]
        for got, want in zip(_run(frozen, x), expected, strict=True):
            np.testing.assert_array_equal(got, want)


def test_a_reshape_that_folds_the_batch_keeps_its_computed_target() -> None:
    frozen = freeze_reshape_targets(_exported(_Shuffles(), (1, 4, 3, 5)))
    rows_reshape = next(n for n in frozen.graph.node if n.output[0] == "rows")
    assert rows_reshape.input[1] not in {i.name for i in frozen.graph.initializer}
    x = np.ones((3, 4, 3, 5), dtype=np.float32)
    assert _run(frozen, x)[1].shape == (36, 5)
