"""BatchNorm statistics of averaged weights, re-estimated on training batches.

The mean of two networks' weights is a network of its own whose activations no longer
have the mean of the two running statistics; as in stochastic weight averaging, the
averaged model's BatchNorm means and variances are measured again on training data.
"""

from __future__ import annotations

from collections.abc import Iterable

import torch
from torch import nn
from tqdm import tqdm

from .checkpoint import checkpoint_config, model_from_checkpoint
from .nn.model import PoseNet
from .train import training_dataset, training_loader


@torch.no_grad()
def reestimate_batchnorm(model: PoseNet, batches: Iterable[torch.Tensor]) -> None:
    """Set every BatchNorm's running mean and variance to their average over ``batches``.

    Args:
        model: the network; left in eval mode.
        batches: image batches (B, 3, H, W) in the network's input format.
    """
    batchnorms = [m for m in model.modules() if isinstance(m, nn.BatchNorm2d)]
    momenta = [bn.momentum for bn in batchnorms]
    for bn in batchnorms:
        bn.reset_running_stats()
        bn.momentum = None  # cumulative average over all batches, not an exponential one
    model.train()
    try:
        for images in batches:
            model(images)
    finally:
        for bn, momentum in zip(batchnorms, momenta, strict=True):
            bn.momentum = momentum
        model.eval()


def reestimate_checkpoint_batchnorm(state: dict, batch_count: int) -> dict:
    """``state`` with its EMA (and model) BatchNorm statistics re-measured.

    The batches are epoch 0 of the checkpoint's own training data and augmentation
    (``batch_count`` batches of its batch size), so its data sources must be on disk.
    """
    config = checkpoint_config(state)
    model = model_from_checkpoint(state)
    loader = training_loader(training_dataset(config), config, batch_count)
    images = (batch[0] for batch in loader)  # batch_count batches: drop_last, exact samples
    reestimate_batchnorm(model, tqdm(images, total=batch_count, desc="BatchNorm statistics"))
    weights = model.state_dict()
    return {**state, "model": weights, "ema": weights}
