"""Starting from an exported model: its weights come back out of the ONNX file (BatchNorms
folded into the convs) and training continues from what the ONNX model computes."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from bislim6d.export.config import load_config
from bislim6d.export.nn.model import PoseNet
from bislim6d.export.onnx_export import export_onnx, model_spec, training_objects
from bislim6d.export.onnx_import import load_onnx_weights, recalibrate_batchnorm
from bislim6d.export.train import Trainer
from bislim6d.runtime.model import load_model

from .cube_dataset import write_cube_dataset

OVERRIDES = (
    "schedule.epochs=1",
    "schedule.epoch_size=4",
    "schedule.batch_size=2",
    "schedule.workers=0",
    "schedule.threads=1",
)


@pytest.fixture(scope="module", params=["cspdarknet", "efficientnet-lite0"])
def exported(tmp_path_factory, request) -> tuple[Path, Path]:
    """(config file, ONNX model of a network with non-trivial BatchNorm statistics), for
    each backbone: their convs and BatchNorms are named differently."""
    tmp = tmp_path_factory.mktemp("import")
    write_cube_dataset(tmp / "cube", 2)
    config_path = tmp / "cube.yaml"
    config_path.write_text(
        f"name: cube\nnetwork: bislim\nsize: n\nbackbone: {request.param}\n"
        "input_size: [128, 160]\nobj_ids: [1]\n"
        f"data:\n  train: [{{root: {tmp / 'cube'}}}]\n"
    )
    config = load_config(config_path)
    torch.manual_seed(0)
    net = PoseNet(config.network_config())
    for bn in (m for m in net.modules() if isinstance(m, torch.nn.BatchNorm2d)):
        bn.weight.data.uniform_(0.5, 1.5)
        bn.bias.data.normal_(0, 0.2)
        bn.running_mean.normal_(0, 0.3)
        bn.running_var.uniform_(0.5, 2.0)
    spec = model_spec(config, training_objects(config), net.strides, None, {})
    export_onnx(net, spec, tmp / "cube.onnx")
    return config_path, tmp / "cube.onnx"


def _images(seed: int) -> torch.Tensor:
    return torch.from_numpy(np.random.default_rng(seed).random((4, 3, 128, 160), np.float32))


def _onnx_raw(path: Path, images: torch.Tensor) -> np.ndarray:
    session, _ = load_model(path)
    return session.run(None, {session.get_inputs()[0].name: images.numpy()})[0]


def _raw(net: PoseNet, images: torch.Tensor) -> np.ndarray:
    with torch.no_grad():
        return net(images).numpy()


def test_loaded_weights_compute_what_the_onnx_model_computes(exported) -> None:
    config_path, onnx_path = exported
    net = PoseNet(load_config(config_path).network_config()).eval()
    load_onnx_weights(net, onnx_path)
    images = _images(1)
    np.testing.assert_allclose(_raw(net, images), _onnx_raw(onnx_path, images), atol=1e-4)


def test_a_keypoints_only_model_fills_the_keypoint_channels_of_a_direct_network(
    exported,
) -> None:
    config_path, onnx_path = exported
    net = PoseNet(load_config(config_path, ("direct_pose=true",)).network_config()).eval()
    load_onnx_weights(net, onnx_path)
    images = _images(4)
    reference = _onnx_raw(onnx_path, images)
    raw = _raw(net, images)
    assert raw.shape[2] == reference.shape[2] + 7
    np.testing.assert_allclose(raw[..., : reference.shape[2]], reference, atol=1e-4)


def test_recalibrated_batchnorms_match_in_train_mode_and_keep_eval_outputs(exported) -> None:
    config_path, onnx_path = exported
    net = PoseNet(load_config(config_path).network_config())
    load_onnx_weights(net, onnx_path)
    images = _images(2)
    reference = _onnx_raw(onnx_path, images)
    recalibrate_batchnorm(net, images)
    np.testing.assert_allclose(_raw(net.eval(), images), reference, atol=1e-4)
    np.testing.assert_allclose(_raw(net.train(), images), reference, atol=1e-3)


def test_training_with_init_starts_from_the_onnx_model(exported, tmp_path) -> None:
    config_path, onnx_path = exported
    config = load_config(config_path, (*OVERRIDES, f"init={onnx_path}"))
    trainer = Trainer(config, tmp_path / "run")
    images = _images(3)
    np.testing.assert_allclose(
        _raw(trainer.ema.model, images), _onnx_raw(onnx_path, images), atol=1e-4
    )
    history = trainer.run()
    assert np.isfinite(history[0]["loss"])


def test_fixed_batchnorms_keep_computing_the_onnx_model_while_training(exported, tmp_path):
    config_path, onnx_path = exported
    overrides = (*OVERRIDES, f"init={onnx_path}", "schedule.lr=1e-12", "schedule.epoch_size=8")
    fixed = Trainer(load_config(config_path, (*overrides, "schedule.fixed_batchnorm=true")),
                    tmp_path / "fixed")  # fmt: skip
    batchnorms = [m for m in fixed.model.modules() if isinstance(m, torch.nn.BatchNorm2d)]
    loaded = [bn.running_var.clone() for bn in batchnorms]
    fixed.run()  # 4 steps whose weight updates vanish: only BatchNorm statistics could move
    assert all(torch.equal(bn.running_var, v) for bn, v in zip(batchnorms, loaded, strict=True))
    assert all(bn.weight.requires_grad for bn in batchnorms)  # scale and shift still train
    images = _images(4)
    reference = _onnx_raw(onnx_path, images)
    np.testing.assert_allclose(_raw(fixed.ema.model, images), reference, atol=1e-4)


def test_a_model_of_another_network_is_refused_naming_the_file(exported, tmp_path) -> None:
    config_path, onnx_path = exported
    other = PoseNet(load_config(config_path, ("size=s",)).network_config())
    with pytest.raises(ValueError, match=r"cube\.onnx.*shape"):
        load_onnx_weights(other, onnx_path)
    not_onnx = tmp_path / "weights.onnx"
    not_onnx.write_bytes(b"not a model")
    with pytest.raises(ValueError, match=r"weights\.onnx: not a readable ONNX model"):
        load_onnx_weights(other, not_onnx)
