"""Loss terms against hand computations on small cases."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from bislim6d.export.decode import predictor_grid
from bislim6d.export.loss import (
    LossConfig,
    ObjectShapes,
    PoseLoss,
    box_iou_terms,
    distance_confidence,
    face_iou,
    rotation_loss,
)
from bislim6d.export.targets import Targets


def test_distance_confidence_matches_the_yolo6d_formula() -> None:
    true = torch.zeros(1, 9, 2)
    pred = torch.zeros(1, 9, 2)
    pred[0, :, 0] = torch.tensor([0, 5, 10, 15, 20, 25, 30, 40, 0], dtype=torch.float32)
    d_th, a = 30.0, 2.0
    expected = [
        (math.exp(a * (1 - d / d_th)) - 1) / (math.exp(a) - 1) if d < d_th else 0.0
        for d in [0, 5, 10, 15, 20, 25, 30, 40, 0]
    ]
    got = distance_confidence(pred, true, d_th, a)
    assert got.item() == pytest.approx(np.mean(expected), rel=1e-6)
    assert distance_confidence(true, true, d_th, a).item() == pytest.approx(1.0)


def test_ciou_of_two_boxes_by_hand() -> None:
    a = torch.tensor([[0.0, 0.0, 4.0, 2.0]])
    b = torch.tensor([[2.0, 0.0, 6.0, 4.0]])
    iou, ciou = box_iou_terms(a, b)
    inter, union = 2 * 2, 8 + 16 - 4
    rho2 = (2 - 4) ** 2 + (1 - 2) ** 2  # centres (2, 1) and (4, 2)
    c2 = 6**2 + 4**2  # enclosing box 6 x 4
    v = 4 / math.pi**2 * (math.atan(4 / 4) - math.atan(4 / 2)) ** 2
    alpha = v / (1 - inter / union + v)
    assert iou.item() == pytest.approx(inter / union, rel=1e-5)
    assert ciou.item() == pytest.approx(inter / union - rho2 / c2 - alpha * v, rel=1e-5)


def test_face_iou_is_one_for_identical_boxes_and_weights_faces() -> None:
    kp = torch.rand(2, 9, 2) * 50
    assert torch.allclose(face_iou(kp, kp, (0.4, 0.3, 0.3)), torch.ones(2))
    shifted = kp.clone()
    shifted[:, 2] += 1000.0  # corner 2 = (min x, min y, max z): only on the z=max face
    assert torch.allclose(face_iou(shifted, kp, (0.4, 0.3, 0.3)), torch.full((2,), 0.7), atol=0.01)


def _one_positive_case(kind: str):
    grid = predictor_grid((32, 32), (8, 16, 32))
    raw = torch.zeros(1, grid.stride.numel(), 19 + 2)
    index = 5  # level 0 (stride 8), row 1, column 1
    target_kp = torch.full((1, 9, 2), 12.0)  # centroid decodes to (2 * 0.5 - 0.5 + 1) * 8 = 12
    target_kp[0, 1:] = torch.tensor([8.0 + 8.0, 8.0])  # corners at raw 1 -> (1 + 1) * 8 = 16
    raw[0, index, 2:18:2] = 0.0  # corners x decode to (0 + 1) * 8 = 8 -> error 8 px = 1 stride
    raw[0, index, 3:18:2] = 0.0  # corners y decode to 8, exact
    targets = Targets(
        torch.tensor([0]), torch.tensor([index]), target_kp, torch.tensor([1]), torch.zeros(1, 7)
    )
    return raw, targets, grid


def test_keypoint_class_and_confidence_terms_by_hand() -> None:
    raw, targets, grid = _one_positive_case("yolo6d")
    cfg = LossConfig(kind="yolo6d", l_pt=1.0, l_conf=2.0, l_cls=3.0)
    loss = PoseLoss(cfg, grid, (32, 32))
    total, terms = loss(raw, targets, epoch=0)
    # 8 corners off by exactly one stride in x: smooth-L1(1) = 0.5 on 8 of 18 coordinates.
    assert terms["pt"] == pytest.approx(0.5 * 8 / 18, rel=1e-5)
    # classes: logits 0 against one-hot -> BCE = log 2 for each of 2 classes
    assert terms["cls"] == pytest.approx(math.log(2), rel=1e-5)
    d_th = cfg.d_th_fraction * 32
    corner_conf = 0.0 if d_th <= 8 else (math.exp(2 * (1 - 8 / d_th)) - 1) / (math.exp(2) - 1)
    c_target = np.mean([1.0] + [corner_conf] * 8)
    n = grid.stride.numel()
    bce_pos = -(c_target * math.log(0.5) + (1 - c_target) * math.log(0.5))
    expected_conf = (cfg.w_obj * bce_pos + cfg.w_noobj * (n - 1) * math.log(2)) / (
        cfg.w_obj + cfg.w_noobj * (n - 1)
    )
    assert terms["conf"] == pytest.approx(expected_conf, rel=1e-5)
    assert total.item() == pytest.approx(
        terms["pt"] + 2 * terms["conf"] + 3 * terms["cls"], rel=1e-5
    )


def test_yolo6d_warmup_switches_confidence_off_and_ploss_adds_ciou() -> None:
    raw, targets, grid = _one_positive_case("yolo6d")
    cfg = LossConfig(kind="yolo6d", conf_warmup_epochs=2)
    warm, terms = PoseLoss(cfg, grid, (32, 32))(raw, targets, epoch=1)
    assert warm.item() == pytest.approx(cfg.l_pt * terms["pt"] + cfg.l_cls * terms["cls"], rel=1e-5)
    ploss = LossConfig(kind="ploss")
    total, terms = PoseLoss(ploss, grid, (32, 32))(raw, targets)
    assert terms["ciou"] > 0
    expected = ploss.l_pt * terms["pt"] + ploss.l_conf * terms["conf"] + ploss.l_cls * terms["cls"]
    assert total.item() == pytest.approx(expected + ploss.l_ciou * terms["ciou"], rel=1e-5)


def test_gradients_reach_the_keypoints() -> None:
    raw, targets, grid = _one_positive_case("ploss")
    raw.requires_grad_(True)
    total, _ = PoseLoss(LossConfig(), grid, (32, 32))(raw, targets)
    total.backward()
    assert raw.grad[0, 5, 2:18].abs().sum() > 0


def _box_corners() -> torch.Tensor:
    """(1, 8, 3) corners of a 0.2 x 0.4 x 0.6 box about its centre (diameters)."""
    half = torch.tensor([0.1, 0.2, 0.3])
    signs = torch.tensor([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)])
    return (signs * half)[None].float()


def test_rotation_loss_takes_the_nearest_corner_for_symmetric_objects() -> None:
    half_turn = torch.diag(torch.tensor([-1.0, -1.0, 1.0]))[None]  # maps the box onto itself
    identity = torch.eye(3)[None]
    corners = _box_corners()
    assert rotation_loss(identity, identity, corners, torch.tensor([False])).item() == 0.0
    own = rotation_loss(half_turn, identity, corners, torch.tensor([False])).item()
    nearest = rotation_loss(half_turn, identity, corners, torch.tensor([True])).item()
    # corner (x, y, z) lands on (-x, -y, z): 2 * |(0.1, 0.2)| away from its own place
    assert own == pytest.approx(2 * math.hypot(0.1, 0.2), rel=1e-6)
    assert nearest == pytest.approx(0.0, abs=1e-7)


def test_direct_terms_by_hand() -> None:
    raw, targets, grid = _one_positive_case("ploss")
    direct = torch.tensor([[1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.5]])
    targets.direct = direct.clone()
    raw = torch.cat([raw, torch.zeros(1, raw.shape[1], 7)], dim=2)
    raw[0, targets.predictor[0], -7:] = direct[0]
    raw[0, targets.predictor[0], -1] += 0.1  # log-depth 0.1 too large: 10.5 % too far
    shapes = ObjectShapes(torch.cat([_box_corners()] * 2), torch.tensor([False, False]))
    loss = PoseLoss(LossConfig(), grid, (32, 32), shapes, num_direct=7)
    _, terms = loss(raw, targets)
    assert terms["depth"] == pytest.approx(0.1, rel=1e-5)
    assert terms["rot"] == pytest.approx(0.0, abs=1e-6)
    # the 6 rotation numbers need not be orthonormal: a scaled first column is the same
    raw[0, targets.predictor[0], -7] = 3.0
    assert loss(raw, targets)[1]["rot"] == pytest.approx(0.0, abs=1e-6)
