"""BatchNorm re-estimation: running statistics become the average over the batches."""

from __future__ import annotations

import torch
from torch import nn

from bislim6d.export.batchnorm import reestimate_batchnorm
from bislim6d.export.nn.model import NetworkConfig, PoseNet


def test_running_statistics_are_the_mean_over_all_batches() -> None:
    torch.manual_seed(0)
    net = PoseNet(NetworkConfig(network="bislim", size="n", num_classes=1)).eval()
    first = next(m for m in net.modules() if isinstance(m, nn.BatchNorm2d))
    first.running_mean.fill_(5.0)  # stale statistics, as after averaging two networks
    first.running_var.fill_(9.0)
    seen: list[torch.Tensor] = []
    hook = first.register_forward_pre_hook(lambda _, inputs: seen.append(inputs[0].clone()))
    batches = [torch.rand(2, 3, 64, 64) * scale for scale in (1.0, 3.0)]
    reestimate_batchnorm(net, batches)
    hook.remove()
    per_batch_means = torch.stack([x.mean(dim=(0, 2, 3)) for x in seen])
    torch.testing.assert_close(first.running_mean, per_batch_means.mean(dim=0))
    per_batch_vars = torch.stack([x.var(dim=(0, 2, 3), unbiased=True) for x in seen])
    torch.testing.assert_close(first.running_var, per_batch_vars.mean(dim=0))
    assert not net.training and first.momentum == 0.03  # the network's own momentum kept
