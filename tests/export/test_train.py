"""Training behaviour: a tiny model overfits a few images and its export recovers their poses;
an interrupted run resumes exactly."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch
from click.testing import CliRunner

from bislim6d.export.cli import export, train
from bislim6d.export.config import load_config
from bislim6d.export.nn.model import PoseNet
from bislim6d.export.train import Trainer, training_dataset
from bislim6d.runtime.direct import decode_direct
from bislim6d.runtime.estimator import PoseEstimator
from bislim6d.runtime.image import read_image
from bislim6d.runtime.keypoints import box_keypoints, project
from bislim6d.runtime.metrics import rotation_error_deg
from bislim6d.runtime.model import load_model

from .cube_dataset import SIZE_MM, K, write_cube_dataset

NO_AUGMENT = [
    "augment.rotation_deg=0",
    "augment.scale=[1, 1]",
    "augment.shift=0",
    "augment.hsv=[0, 0, 0]",
    "augment.blur_p=0",
    "augment.noise_p=0",
    "augment.occluder_p=0",
]


def _config(root: Path, tmp_path: Path, *extra: str) -> Path:
    path = tmp_path / "cube.yaml"
    path.write_text(
        f"name: cube\nnetwork: bislim\nsize: n\ninput_size: [160, 160]\nobj_ids: [1]\n"
        f"class_names: [cube]\ndata:\n  train: [{{root: {root}}}]\n"
    )
    return path


@pytest.fixture(scope="module")
def cube_root(tmp_path_factory) -> tuple[Path, list]:
    root = tmp_path_factory.mktemp("cube")
    return root, write_cube_dataset(root, 4)


def test_a_tiny_model_overfits_and_its_export_recovers_the_poses(cube_root, tmp_path) -> None:
    """The keypoints (PnP) and the direct pose channels, trained together, both recover
    the training poses."""
    root, poses = cube_root
    overrides = (
        "direct_pose=true",
        *NO_AUGMENT,
        "schedule.epochs=1",
        "schedule.epoch_size=2400",
        "schedule.batch_size=4",
        "schedule.lr=0.004",
        "schedule.warmup_epochs=0.05",
        "schedule.workers=0",
        "schedule.threads=1",
        "schedule.ema_decay=0.9",
        "schedule.final_lr_fraction=0.02",
        # fp32 on every CPU (amp auto would take bf16 on CPUs with AMX): the bounds below
        # were measured in fp32; with bf16 one view's depth was 20% off (Xeon with AMX)
        "schedule.amp='off'",
    )
    args = [str(_config(root, tmp_path)), "--out", str(tmp_path / "run"), "--no-val"]
    result = CliRunner().invoke(train, args + [a for o in overrides for a in ("--set", o)])
    assert result.exit_code == 0, result.output
    result = CliRunner().invoke(export, [str(tmp_path / "run" / "last.pt")])
    assert result.exit_code == 0, result.output
    estimator = PoseEstimator(tmp_path / "run" / "cube.onnx", camera=K, conf=0.3, pose="pnp")
    corners = box_keypoints(np.full(3, -SIZE_MM / 2), np.full(3, SIZE_MM))
    found = [
        estimator(read_image(root / "train" / "000000" / "rgb" / f"{i:06d}.png"))
        for i in range(len(poses))
    ]
    assert all(found), "an image with nothing detected"
    best = [detections[0] for detections in found]
    errors_px = [
        np.linalg.norm(d.keypoints - project(corners, R, t, K), axis=1).mean()
        for d, (R, t) in zip(best, poses, strict=True)
    ]
    # What this catches is a pipeline that does not fit together (normalisation, channel
    # order, grid offsets, PnP conventions between training, export and runtime): that costs
    # tens of pixels and degrees. After 600 steps the tiny model sits at 2-5 px (a 65 px
    # cube: up to ~7 degrees), and where in that range depends on float rounding (1 ulp of
    # input scaling moved the mean from under 2 px to 2.9 px), so the bounds leave room.
    # PnP's depth from keypoints a few px off on a 65 px cube can be 10-15% off: 12% for
    # one view on a Xeon with AVX-512, where the same seed trains to other weights than on
    # AVX2; a broken pipeline is off by far more. One view's rotation is 15.7 degrees off
    # by PnP and 18.0 by the direct channels on a family-23 AMD EPYC (AVX2), hence 20.
    assert np.mean(errors_px) < 5.0, errors_px  # the 2D projection criterion, on average
    for d, (R, t) in zip(best, poses, strict=True):
        assert d.pose_ok
        assert rotation_error_deg(d.R, R) < 20
        assert np.linalg.norm(d.t - t) < 0.2 * np.linalg.norm(t)
    direct = PoseEstimator(tmp_path / "run" / "cube.onnx", camera=K, conf=0.3, pose="direct")
    for i, (R, t) in enumerate(poses):
        d = direct(read_image(root / "train" / "000000" / "rgb" / f"{i:06d}.png"))[0]
        assert rotation_error_deg(d.R, R) < 20
        assert abs(d.t[2] - t[2]) < 0.05 * t[2]


def test_direct_targets_are_the_poses_of_the_training_views(cube_root, tmp_path) -> None:
    root, poses = cube_root
    plain = training_dataset(load_config(_config(root, tmp_path), NO_AUGMENT))
    zoom = [*NO_AUGMENT[:1], "augment.scale=[1.5, 1.5]", *NO_AUGMENT[2:]]
    zoomed = training_dataset(load_config(_config(root, tmp_path), zoom))
    for index, (R, t) in enumerate(poses):
        _, keypoints, _, direct = plain[index]
        R_direct, t_direct = decode_direct(
            direct.astype(np.float64), keypoints[:, 0].astype(np.float64), np.zeros((1, 3)), K
        )  # the cube's keypoint-0 centre is its model origin
        assert rotation_error_deg(R_direct[0], R) < 0.01
        np.testing.assert_allclose(t_direct[0], t, atol=0.05)
        # A zoom about the principal point scales f and the object alike: only the depth
        # channel changes, by -log(1.5); the allocentric rotation stays.
        zoomed_direct = zoomed[index][3]
        np.testing.assert_allclose(zoomed_direct[:, :6], direct[:, :6], atol=1e-6)
        np.testing.assert_allclose(zoomed_direct[:, 6], direct[:, 6] - np.log(1.5), atol=1e-5)


def test_resume_continues_exactly_like_an_uninterrupted_run(cube_root, tmp_path) -> None:
    root, _ = cube_root
    overrides = (
        "schedule.epochs=2",
        "schedule.epoch_size=4",
        "schedule.batch_size=2",
        "schedule.workers=0",
        "schedule.threads=1",
        "augment.occluder_p=0",
    )
    config = load_config(_config(root, tmp_path), overrides)
    straight = Trainer(config, tmp_path / "straight").run()
    interrupted = Trainer(config, tmp_path / "resumed")
    interrupted.config.schedule.epochs = 1
    interrupted.run()
    config.schedule.epochs = 2
    resumed = Trainer(config, tmp_path / "resumed", resume=True).run()
    assert resumed[0]["loss"] == straight[0]["loss"]
    assert resumed[1]["loss"] == pytest.approx(straight[1]["loss"], rel=1e-6)


def test_the_memory_layout_changes_the_speed_not_the_training(cube_root, tmp_path) -> None:
    root, _ = cube_root
    overrides = ("schedule.epochs=1", "schedule.epoch_size=4", "schedule.batch_size=2")
    overrides += ("schedule.workers=0", "schedule.threads=1", "schedule.amp='off'")
    # SGD: the step follows the gradient; AdamW's first steps normalise it, which blows a
    # rounding difference in a near-zero gradient up to a whole learning rate.
    overrides += ("schedule.optimizer=sgd",)
    runs = {}
    for layout in ("channels_last", "contiguous"):
        config = load_config(
            _config(root, tmp_path), (*overrides, f"schedule.memory_format={layout}")
        )
        trainer = Trainer(config, tmp_path / layout)
        history = trainer.run()
        conv = next(m for m in trainer.model.modules() if isinstance(m, torch.nn.Conv2d))
        nhwc = conv.weight.is_contiguous(memory_format=torch.channels_last)
        runs[layout] = history[0]["loss"], trainer.model.state_dict(), nhwc
    nhwc_loss, nhwc_weights, nhwc_is_nhwc = runs["channels_last"]
    nchw_loss, nchw_weights, nchw_is_nhwc = runs["contiguous"]
    assert (nhwc_is_nhwc, nchw_is_nhwc) == (True, False)
    assert nhwc_loss == pytest.approx(nchw_loss, rel=1e-5)
    for name, weight in nchw_weights.items():
        if weight.is_floating_point():
            change = torch.linalg.vector_norm(nhwc_weights[name] - weight)
            assert change <= 1e-3 * torch.linalg.vector_norm(weight) + 1e-5, name


def test_an_unknown_memory_layout_is_a_config_error(cube_root, tmp_path) -> None:
    root, _ = cube_root
    with pytest.raises(ValueError, match="schedule.memory_format.*channels_last or contiguous"):
        load_config(_config(root, tmp_path), ("schedule.memory_format=nhwc",))


def test_export_at_another_input_size_runs_at_that_size(cube_root, tmp_path) -> None:
    root, _ = cube_root
    overrides = ("schedule.epochs=1", "schedule.epoch_size=2", "schedule.batch_size=2")
    overrides += ("schedule.workers=0", "schedule.threads=1")
    args = [str(_config(root, tmp_path)), "--out", str(tmp_path / "run"), "--no-val"]
    result = CliRunner().invoke(train, args + [a for o in overrides for a in ("--set", o)])
    assert result.exit_code == 0, result.output
    checkpoint = str(tmp_path / "run" / "last.pt")
    out = tmp_path / "wide.onnx"
    result = CliRunner().invoke(export, [checkpoint, "--out", str(out), "--input-size", "192x256"])
    assert result.exit_code == 0, result.output
    _, spec = load_model(out)
    assert spec.input_size == (192, 256)
    assert spec.training["input_size"] == [160, 160]
    assert spec.training["data"] == [root.name], "data named by folder, no build paths"
    assert spec.training["backbone"] == "cspdarknet"
    image = read_image(root / "train" / "000000" / "rgb" / "000000.png")
    PoseEstimator(out, camera=K, conf=0.0)(image)  # runs at 192x256 without a shape error
    result = CliRunner().invoke(export, [checkpoint, "--out", str(out), "--input-size", "200x256"])
    assert result.exit_code == 2
    assert "multiples of 32" in result.output


def _lite_config(root: Path, tmp_path: Path, *overrides: str):
    extra = ("backbone=efficientnet-lite0", "pretrained=false", "schedule.epoch_size=2")
    extra += ("schedule.batch_size=2", "schedule.workers=0", "schedule.threads=1")
    return load_config(_config(root, tmp_path), (*NO_AUGMENT, *extra, *overrides))


def test_frozen_backbone_blocks_hold_still_until_the_unfreeze_epoch(cube_root, tmp_path) -> None:
    root, _ = cube_root
    config = _lite_config(
        root, tmp_path, "schedule.epochs=2", "schedule.freeze_blocks=4", "schedule.unfreeze_epoch=1"
    )
    trainer = Trainer(config, tmp_path / "run")
    body = trainer.model.backbone.body
    frozen_before = [p.clone() for m in body.frozen_modules(4) for p in m.parameters()]
    stats_before = body._bn0.running_mean.clone()
    later_before = body._blocks[10]._project_conv.weight.clone()
    trainer.run(max_steps=1)  # epoch 0: blocks 0-3 frozen
    frozen_after = [p for m in body.frozen_modules(4) for p in m.parameters()]
    assert all(torch.equal(a, b) for a, b in zip(frozen_before, frozen_after, strict=True))
    assert torch.equal(body._bn0.running_mean, stats_before)
    assert not torch.equal(body._blocks[10]._project_conv.weight, later_before)
    trainer.run(max_steps=1)  # ends epoch 0, then a step of epoch 1, where everything trains
    assert trainer.epoch == 1
    assert not torch.equal(body._bn0.running_mean, stats_before)


def test_cropped_training_samples_are_windows_of_the_whole_input(cube_root, tmp_path) -> None:
    root, _ = cube_root
    whole = training_dataset(_lite_config(root, tmp_path))
    cropped = training_dataset(_lite_config(root, tmp_path, "crop_size=[96, 64]"))
    for index in range(len(whole)):
        image, keypoints, _, direct = whole[index]
        window, window_keypoints, _, window_direct = cropped[index]
        assert window.shape == (3, 96, 64)
        offset = keypoints[0, 0] - window_keypoints[0, 0]  # where the window was cut
        assert np.allclose(keypoints - offset, window_keypoints, atol=1e-4)
        assert np.allclose(offset, np.round(offset)), "windows are cut on the pixel grid"
        x, y = np.round(offset).astype(int)
        inside = window_keypoints[0, 0]
        assert 0 <= inside[0] < 64 and 0 <= inside[1] < 96, "the window holds the object"
        # the same pixels, up to one grey level: OpenCV's warp can round a pixel
        # differently when its output starts elsewhere (seen with AVX-512, 83 of 18432)
        crop = image[:, y : y + 96, x : x + 64]
        assert torch.allclose(window, crop, rtol=0, atol=1.01 / 255)
        assert np.array_equal(direct, window_direct), "a window keeps the direct pose"


def test_a_run_stopped_within_an_epoch_resumes_exactly(cube_root, tmp_path) -> None:
    root, _ = cube_root
    overrides = ("schedule.epochs=2", "schedule.epoch_size=8", "schedule.batch_size=2")
    overrides += ("schedule.workers=0", "schedule.threads=1", "augment.occluder_p=0")
    config = load_config(_config(root, tmp_path), overrides)
    straight = Trainer(config, tmp_path / "straight")
    straight.run()
    Trainer(config, tmp_path / "resumed").run(max_steps=6)  # 2 of epoch 1's 4 steps
    resumed = Trainer(config, tmp_path / "resumed", resume=True)
    assert (resumed.epoch, resumed.epoch_step) == (1, 2)
    resumed.run()
    weights = straight.model.state_dict()
    assert all(torch.equal(v, weights[k]) for k, v in resumed.model.state_dict().items())
    assert [r["loss"] for r in resumed.history] == [r["loss"] for r in straight.history]


def test_quantization_aware_training_rounds_the_step_and_saves_fp32_weights(
    cube_root, tmp_path
) -> None:
    root, _ = cube_root
    overrides = ("schedule.epochs=1", "schedule.epoch_size=2", "schedule.batch_size=2")
    overrides += ("schedule.workers=0", "schedule.threads=1", "schedule.amp='off'")
    config = load_config(_config(root, tmp_path), (*overrides, "schedule.quantization_aware=true"))
    trainer = Trainer(config, tmp_path / "run")
    trainer.run()
    x = torch.rand(1, 3, 160, 160)
    with torch.no_grad():
        rounded = trainer.model.eval()(x)
        trainer.fake_quant.remove()
        plain = trainer.model(x)
    assert not torch.allclose(rounded, plain, atol=1e-4)
    saved = PoseNet(config.network_config()).eval()
    saved.load_state_dict(torch.load(tmp_path / "run" / "last.pt", weights_only=True)["model"])
    with torch.no_grad():
        # the checkpoint holds the plain fp32 network (to rounding: NCHW here, NHWC there)
        assert torch.allclose(saved(x), plain, atol=1e-5)
