"""Checkpoint averaging: the mean of the weights, refused for networks that differ."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch
from click.testing import CliRunner

from bislim6d.export.checkpoint import (
    load_checkpoint,
    load_checkpoint_weights,
    model_from_checkpoint,
    save_checkpoint,
)
from bislim6d.export.cli import average
from bislim6d.export.config import load_config
from bislim6d.export.nn.model import PoseNet


def _checkpoint(tmp_path: Path, name: str, seed: int, obj_ids: str = "[1]") -> Path:
    config_path = tmp_path / f"{name}.yaml"
    config_path.write_text(
        f"name: {name}\nnetwork: bislim\nsize: n\ninput_size: [64, 64]\nobj_ids: {obj_ids}\n"
        f"data:\n  train: [{{root: {tmp_path}}}]\n"
    )
    config = load_config(config_path)
    torch.manual_seed(seed)
    net = PoseNet(config.network_config())
    with torch.no_grad():  # every float tensor distinct, BatchNorm statistics included
        for tensor in net.state_dict().values():
            if tensor.is_floating_point():
                tensor.uniform_(0.5, 1.5)
    state = {"config": config.to_dict(), "model": net.state_dict(), "ema": net.state_dict()}
    path = tmp_path / f"{name}.pt"
    save_checkpoint({**state, "epoch": seed}, path)
    return path


def test_average_writes_the_mean_of_the_weights(tmp_path: Path) -> None:
    a, b = _checkpoint(tmp_path, "a", 1), _checkpoint(tmp_path, "b", 2)
    out = tmp_path / "mean.pt"
    result = CliRunner().invoke(average, [str(a), str(b), "--out", str(out)])
    assert result.exit_code == 0, result.output
    wa, wb = load_checkpoint(a)["ema"], load_checkpoint(b)["ema"]
    averaged = load_checkpoint(out)
    for key, value in averaged["ema"].items():
        if value.is_floating_point():
            torch.testing.assert_close(value, (wa[key] + wb[key]) / 2)
        else:
            assert torch.equal(value, wa[key])
    assert not any(torch.equal(wa[k], wb[k]) for k in wa if wa[k].is_floating_point())
    assert averaged["averaged_from"] == ["a", "b"]  # the runs' config names
    model_from_checkpoint(averaged)  # loads into the network


@pytest.mark.parametrize("obj_ids", ["[2]", "[1, 2]"], ids=["other class", "more classes"])
def test_average_refuses_networks_that_differ(tmp_path: Path, obj_ids: str) -> None:
    a, b = _checkpoint(tmp_path, "a", 1), _checkpoint(tmp_path, "b", 2, obj_ids)
    out = tmp_path / "mean.pt"
    result = CliRunner().invoke(average, [str(a), str(b), "--out", str(out)])
    assert result.exit_code != 0
    assert str(b) in result.output and "different network or classes" in result.output
    assert not out.exists()


def test_average_keeps_an_existing_output_without_force(tmp_path: Path) -> None:
    a, b = _checkpoint(tmp_path, "a", 1), _checkpoint(tmp_path, "b", 2)
    out = tmp_path / "mean.pt"
    out.write_bytes(b"user data")
    result = CliRunner().invoke(average, [str(a), str(b), "--out", str(out)])
    assert result.exit_code != 0 and "--force" in result.output
    assert out.read_bytes() == b"user data"


def test_average_with_batchnorm_statistics_needs_the_training_data(tmp_path: Path) -> None:
    a, b = _checkpoint(tmp_path, "a", 1), _checkpoint(tmp_path, "b", 2)
    out = tmp_path / "mean.pt"
    args = [str(a), str(b), "--out", str(out), "--bn-batches", "2"]
    result = CliRunner().invoke(average, args)
    assert result.exit_code != 0 and str(tmp_path) in result.output, result.output
    assert "Traceback" not in result.output and not out.exists()


def test_a_keypoints_only_checkpoint_starts_a_network_with_direct_channels(
    tmp_path: Path,
) -> None:
    path = _checkpoint(tmp_path, "plain", seed=3)
    plain = model_from_checkpoint(load_checkpoint(path))
    config = load_config(tmp_path / "plain.yaml", ["direct_pose=true"])
    direct = PoseNet(config.network_config())
    fresh = direct.head.convs[0].bias[-7:].detach().clone()
    load_checkpoint_weights(direct, path)
    images = torch.rand(2, 3, 64, 64)
    with torch.no_grad():
        kept, widened = plain(images), direct.eval()(images)
    assert widened.shape[2] == kept.shape[2] + 7
    assert torch.allclose(widened[..., : kept.shape[2]], kept, atol=1e-5)
    assert torch.equal(direct.head.convs[0].bias[-7:], fresh), "direct channels stay initial"


def _touch(path: str) -> None:
    Path(path).touch()


class _Trap:
    """Unpickling it would call ``_touch(marker)``: code that a checkpoint file runs."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return _touch, (str(self.marker),)


def test_a_checkpoint_that_would_run_code_is_refused_unrun(tmp_path: Path) -> None:
    marker = tmp_path / "ran"
    path = tmp_path / "trap.pt"
    torch.save({"config": {}, "ema": {}, "extra": _Trap(marker)}, path)
    with pytest.raises(ValueError, match="Python objects other than tensors"):
        load_checkpoint(path)
    assert not marker.exists()
