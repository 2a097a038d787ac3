"""The direct-pose heads' parts: in-graph axis-angle rotations, attention, MagicCubeNet."""

from __future__ import annotations

import cv2
import numpy as np
import torch

from bislim6d.export.nn.densenet import SelfAttention2d
from bislim6d.export.nn.model import NetworkConfig, PoseNet
from bislim6d.export.nn.subnets import rotation_columns


def test_axis_angle_columns_are_the_rodrigues_rotation():
    vectors = np.random.default_rng(0).normal(size=(10, 3)) * 1.5
    columns = rotation_columns(torch.tensor(vectors, dtype=torch.float64)[:, :, None, None])
    for v, c in zip(vectors, columns[:, :, 0, 0].numpy(), strict=True):
        R = cv2.Rodrigues(v)[0]
        np.testing.assert_allclose(c, np.concatenate([R[:, 0], R[:, 1]]), atol=1e-9)


def test_self_attention_sees_the_whole_map():
    torch.manual_seed(0)
    attention = SelfAttention2d(16, heads=4).eval()
    x = torch.randn(1, 16, 5, 6)
    changed = x.clone()
    changed[0, :, 4, 5] += 3.0  # one far corner
    with torch.no_grad():
        difference = (attention(changed) - attention(x))[0, :, 0, 0].abs().max()
    assert difference > 1e-4, "a 1x1-conv block would leave the opposite corner unchanged"


def test_magiccube_returns_its_training_loss_and_exports_without_it():
    model = PoseNet(NetworkConfig("magiccube", "n", 2)).train()
    raw, cube_loss = model(torch.rand(2, 3, 64, 64), auxiliary=True)
    assert cube_loss.item() > 0 and cube_loss.requires_grad
    cube_loss.backward()
    assert model.magic_cube.attend_first.mix.conv.weight.grad.abs().sum() > 0
    plain = model.eval()(torch.rand(1, 3, 64, 64))
    assert plain.shape[2] == raw.shape[2] == 19 + 2 + 7
