"""Initialise a network from a bislim6d ONNX model: fine-tune what was shipped.

The exporter folds every BatchNorm into the conv before it, so an ONNX model holds
``W' = W * gamma / sigma`` and ``b' = beta - gamma * mu / sigma`` per channel, not the
BatchNorm parameters. Loading puts ``W'`` back into the conv and makes the BatchNorm add
``b'``; ``recalibrate_batchnorm`` then gives each BatchNorm the statistics of a real batch
so that training-mode forward passes (batch statistics) compute what the ONNX model does.

A model without direct pose channels may initialise a network with them: its head convs
fill the keypoint, confidence and class channels, and the direct channels keep their
initialisation.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import onnx
import torch
from onnx import numpy_helper
from torch import nn

from .nn.blocks import BN_EPS
from .nn.model import PoseNet


def load_onnx_weights(model: PoseNet, path: str | Path) -> None:
    """Copy an exported model's weights into ``model`` (same network, size and classes).

    Raises:
        ValueError: the file is not an ONNX model, or its weights do not fit ``model``.
    """
    path = Path(path)
    try:
        proto = onnx.load(str(path))
    except Exception as exc:  # onnx raises DecodeError, OSError, ...
        raise ValueError(f"{path}: not a readable ONNX model ({exc})") from None
    weights = {i.name: numpy_helper.to_array(i) for i in proto.graph.initializer}
    for node in proto.graph.node:  # the exporter shares equal tensors through Identity nodes
        if node.op_type == "Identity" and node.input[0] in weights:
            weights[node.output[0]] = weights[node.input[0]]
    state = {name: value.clone() for name, value in model.state_dict().items()}
    loaded: set[str] = set()
    _widen_head_weights(model, weights, proto)
    batchnorm_of = _batchnorm_after_conv(model)
    for node in proto.graph.node:
        if node.op_type == "Conv":
            loaded |= _load_conv(node, weights, state, batchnorm_of, path)
    for name, value in weights.items():  # tensors the exporter kept under their torch names
        if name in state and name not in loaded:
            _assign(state, name, value, path)
            loaded.add(name)
    missing = [
        n
        for n in state
        if n not in loaded
        and not n.endswith("num_batches_tracked")
        and not n.startswith("magic_cube.")  # a training loss: not in the exported graph
    ]
    if missing:
        raise ValueError(
            f"{path}: no weights for {len(missing)} tensors of the network (e.g. {missing[0]}): "
            "was it exported from this network, size and number of classes?"
        )
    model.load_state_dict(state)


def _widen_head_weights(
    model: PoseNet, weights: dict[str, np.ndarray], proto: onnx.ModelProto
) -> None:
    """Give a keypoints-only file's head convs the network's direct channels, in place."""
    for node in proto.graph.node:
        module = _module_name(node.name) if node.op_type == "Conv" else ""
        if not module.startswith("head.convs."):
            continue
        conv = model.get_submodule(module)
        for name, own in zip(node.input[1:3], (conv.weight, conv.bias), strict=False):
            if name in weights:
                value = torch.from_numpy(np.array(weights[name]))
                weights[name] = model.head.widened(value, own).numpy()


def _batchnorm_after_conv(model: PoseNet) -> dict[str, str]:
    """Conv module name -> the BatchNorm that takes its output, as one forward pass runs
    them (``a.conv`` -> ``a.bn`` in the CSP blocks, ``_depthwise_conv`` -> ``_bn1`` in
    EfficientNet-Lite)."""
    names = {m: n for n, m in model.named_modules()}
    producer: dict[int, str] = {}
    pairs: dict[str, str] = {}

    def remember(conv: nn.Module, _inputs: tuple, output: torch.Tensor) -> None:
        producer[id(output)] = names[conv]

    def pair(bn: nn.Module, inputs: tuple) -> None:
        conv = producer.get(id(inputs[0]))
        if conv is not None:
            pairs[conv] = names[bn]

    hooks = [
        m.register_forward_hook(remember)
        if isinstance(m, nn.Conv2d)
        else m.register_forward_pre_hook(pair)
        for m in model.modules()
        if isinstance(m, nn.Conv2d | nn.BatchNorm2d)
    ]
    was_training = model.training
    try:
        with torch.no_grad():
            model.eval()(torch.zeros(1, 3, 64, 64))
    finally:
        for hook in hooks:
            hook.remove()
        model.train(was_training)
    return pairs


def _load_conv(
    node: onnx.NodeProto,
    weights: dict[str, np.ndarray],
    state: dict,
    batchnorm_of: dict[str, str],
    path: Path,
) -> set[str]:
    """Load one Conv node (``/a/b/conv/Conv`` -> module ``a.b.conv``) and the bias folded
    from its BatchNorm; the state names it set."""
    module = _module_name(node.name)
    weight = weights.get(node.input[1])
    bias = weights.get(node.input[2]) if len(node.input) > 2 else None
    if weight is None or f"{module}.weight" not in state:
        return set()  # not a conv of this network: its tensors stay unloaded (an error)
    _assign(state, f"{module}.weight", weight, path)
    names = {f"{module}.weight"}
    bn = batchnorm_of.get(module)
    if bias is not None and bn is not None:
        _assign(state, f"{bn}.bias", bias, path)  # BN(x) = x + b': running_var 1 - eps
        state[f"{bn}.weight"].fill_(1.0)
        state[f"{bn}.running_mean"].zero_()
        state[f"{bn}.running_var"].fill_(1.0 - BN_EPS)
        names |= {f"{bn}.{p}" for p in ("weight", "bias", "running_mean", "running_var")}
    return names


def _module_name(node_name: str) -> str:
    """The torch module of an exported node: '/neck/m/m.0/cv1/conv/Conv' -> 'neck.m.0.cv1.conv'.

    The exporter names a scope by the module's attribute name, and a child of a
    Sequential by 'parent.index'.
    """
    scopes = node_name.strip("/").split("/")[:-1]
    parts: list[str] = []
    for scope in scopes:
        parts.append(scope.removeprefix(f"{parts[-1]}.") if parts else scope)
    return ".".join(parts)


def _assign(state: dict, name: str, value: np.ndarray, path: Path) -> None:
    target = state[name]
    if tuple(target.shape) != value.shape:
        raise ValueError(
            f"{path}: {name} has shape {value.shape}, the network expects {tuple(target.shape)}"
        )
    target.copy_(torch.from_numpy(np.array(value)))


@torch.no_grad()
def recalibrate_batchnorm(model: PoseNet, images: torch.Tensor) -> None:
    """Re-express every BatchNorm around the statistics of ``images`` (B, 3, H, W).

    Eval-mode outputs do not change (up to rounding); training-mode outputs on batches like
    ``images`` now match them, so training continues from the loaded model instead of
    from a network whose BatchNorms rescale every layer.
    """
    batchnorms = [m for m in model.modules() if isinstance(m, nn.BatchNorm2d)]
    momenta = [bn.momentum for bn in batchnorms]
    hooks = [bn.register_forward_pre_hook(_match_batch) for bn in batchnorms]
    was_training = model.training
    try:
        for bn in batchnorms:
            bn.momentum = 0.0  # the pass must not move the running statistics set here
        model.train()
        model(images)
    finally:
        for bn, momentum, hook in zip(batchnorms, momenta, hooks, strict=True):
            bn.momentum = momentum
            hook.remove()
        model.train(was_training)


def _match_batch(bn: nn.BatchNorm2d, inputs: tuple[torch.Tensor]) -> None:
    """Set (mu, var, gamma, beta) so that BN(x) = x * a + b is unchanged for this batch.

    In eval mode the BatchNorm computes ``(x - mu) / s * gamma + beta`` with
    ``s = sqrt(var + eps)``: with mu, var the batch's own statistics, gamma = s * a and
    beta = mu * a + b, this is ``x * a + b`` in eval and in train mode alike.
    """
    x = inputs[0]
    s = torch.sqrt(bn.running_var + bn.eps)
    a = bn.weight / s
    b = bn.bias - bn.running_mean * a
    mean = x.mean(dim=(0, 2, 3))
    var = x.var(dim=(0, 2, 3), unbiased=False)
    bn.running_mean.copy_(mean)
    bn.running_var.copy_(var)
    bn.weight.copy_(torch.sqrt(var + bn.eps) * a)
    bn.bias.copy_(mean * a + b)
