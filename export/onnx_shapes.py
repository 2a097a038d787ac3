"""Constant Reshape targets in an exported graph whose only dynamic axis is the batch.

The TorchScript exporter records every ``x.shape`` read of the network (the channel
shuffles of GSConv, the heads' flattening) as ``Shape -> Gather -> Unsqueeze -> Concat``
chains feeding ``Reshape``. onnxruntime cannot fold them while the batch axis is
symbolic, so they run on every frame, and in an INT8 (QDQ) graph each ``Shape`` of a
quantized tensor also makes onnxruntime dequantize the whole tensor only to read its
shape. With a fixed input size every Reshape target is known except the batch, so it is
written as a constant ``[-1, d1, d2, ...]`` and the shape chains are removed: the same
outputs for every batch size, fewer nodes.
"""

from __future__ import annotations

import numpy as np
import onnx
import onnxruntime as ort
from onnx import helper, numpy_helper

PROBE_BATCHES = (1, 2)


def freeze_reshape_targets(proto: onnx.ModelProto) -> onnx.ModelProto:
    """A copy of ``proto`` with each batch-first Reshape's target shape a constant.

    A Reshape is frozen when its output, probed at batch 1 and 2 (zeros), has the batch
    as axis 0 and the same other axes both times; any other Reshape keeps its computed
    target. Nodes and initializers that no longer reach an output are dropped.
    """
    reshapes = [n for n in proto.graph.node if n.op_type == "Reshape"]
    if not reshapes:
        return proto
    probed = [_reshape_output_shapes(proto, reshapes, batch) for batch in PROBE_BATCHES]
    frozen = onnx.ModelProto()
    frozen.CopyFrom(proto)
    for node in frozen.graph.node:
        if node.op_type != "Reshape":
            continue
        shapes = [shapes_at[node.output[0]] for shapes_at in probed]
        if _batch_first(shapes):
            name = f"{node.output[0]}/target_shape"
            target = np.array([-1, *shapes[0][1:]], dtype=np.int64)
            frozen.graph.initializer.append(numpy_helper.from_array(target, name))
            node.input[1] = name
    _drop_unused(frozen.graph)
    return frozen


def _batch_first(shapes: list[tuple[int, ...]]) -> bool:
    """Whether the shapes probed at ``PROBE_BATCHES`` differ only in axis 0, the batch."""
    batches = [s[0] for s in shapes]
    return batches == list(PROBE_BATCHES) and len({s[1:] for s in shapes}) == 1


def _reshape_output_shapes(
    proto: onnx.ModelProto, reshapes: list[onnx.NodeProto], batch: int
) -> dict[str, tuple[int, ...]]:
    """Output shape of each Reshape when the graph runs on float32 zeros of batch
    ``batch`` (every symbolic input axis is taken as the batch: the exporter leaves only
    that one symbolic)."""
    probe = onnx.ModelProto()
    probe.CopyFrom(proto)
    names = [n.output[0] for n in reshapes]
    probe.graph.output.extend(helper.make_empty_tensor_value_info(n) for n in names)
    options = ort.SessionOptions()
    options.graph_optimization_level = ort.GraphOptimizationLevel.ORT_DISABLE_ALL
    session = ort.InferenceSession(
        probe.SerializeToString(), options, providers=["CPUExecutionProvider"]
    )
    feeds = {}
    for graph_input in session.get_inputs():
        dims = [batch if not isinstance(d, int) else d for d in graph_input.shape]
        feeds[graph_input.name] = np.zeros(dims, dtype=np.float32)
    return {n: tuple(v.shape) for n, v in zip(names, session.run(names, feeds), strict=True)}


def _drop_unused(graph: onnx.GraphProto) -> None:
    """Remove the nodes and initializers that no graph output depends on."""
    needed = {o.name for o in graph.output}
    kept = []
    for node in reversed(graph.node):
        if any(o in needed for o in node.output):
            kept.append(node)
            needed.update(i for i in node.input if i)
    del graph.node[:]
    graph.node.extend(reversed(kept))
    initializers = [i for i in graph.initializer if i.name in needed]
    del graph.initializer[:]
    graph.initializer.extend(initializers)
