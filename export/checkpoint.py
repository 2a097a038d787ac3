"""Checkpoints: atomic save, load, and the model they hold."""

from __future__ import annotations

import errno
import pickle
import zipfile
from pathlib import Path

import torch

from .config import TrainConfig, config_from_dict
from .nn.model import PoseNet

#: How torch's weights-only unpickler starts its message for a forbidden object.
_OTHER_OBJECTS = "Weights only load failed"


def save_checkpoint(state: dict, path: Path) -> None:
    """torch.save to a temporary file, then rename: an interrupted save never corrupts.

    Raises:
        OSError: the file could not be written (the temporary file is removed).
    """
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    try:
        torch.save(state, tmp)
        tmp.replace(path)
    except RuntimeError as exc:  # torch's file writer reports a failed write this way
        tmp.unlink(missing_ok=True)
        raise OSError(errno.EIO, str(exc), str(path)) from None
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def load_checkpoint(path: str | Path) -> dict:
    """Read a checkpoint written by ``bislim6d train``; clear error if it is not one."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: checkpoint not found")
    if not zipfile.is_zipfile(path):  # torch.save writes a zip archive
        raise ValueError(
            f"{path}: not a readable checkpoint (not a torch zip archive: truncated, damaged "
            "or another kind of file)"
        )
    try:
        # tensors and plain data only: unpickling other objects could run any code
        state = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises many types for a bad file
        if isinstance(exc, pickle.UnpicklingError) and str(exc).startswith(_OTHER_OBJECTS):
            raise ValueError(
                f"{path}: holds Python objects other than tensors and plain data, so it was "
                "not written by bislim6d train; not loaded, since unpickling them could run "
                "code"
            ) from None
        raise ValueError(f"{path}: not a readable checkpoint ({exc})") from None
    if not isinstance(state, dict) or "config" not in state or "ema" not in state:
        raise ValueError(f"{path}: not a bislim6d training checkpoint")
    return state


def checkpoint_config(state: dict) -> TrainConfig:
    """The training configuration stored in a checkpoint."""
    return config_from_dict(state["config"])


def model_from_checkpoint(state: dict, use_ema: bool = True) -> PoseNet:
    """Rebuild the network of a checkpoint (EMA weights by default), in eval mode."""
    net = PoseNet(checkpoint_config(state).network_config())
    net.load_state_dict(state["ema"] if use_ema else state["model"])
    return net.eval()


def load_checkpoint_weights(model: PoseNet, path: str | Path) -> None:
    """Copy a training checkpoint's EMA weights into ``model`` (fine-tuning).

    The checkpoint must hold the same network, size and classes; one without direct pose
    channels may start a network with them (``PoseHead.widened``).

    Raises:
        ValueError: not a checkpoint, or its weights do not fit ``model``.
    """
    own = model.state_dict()
    weights = {
        name: model.head.widened(value, own[name]) if name.startswith("head.convs.") else value
        for name, value in load_checkpoint(path)["ema"].items()
        if name in own
    }
    try:
        model.load_state_dict(weights)
    except RuntimeError as exc:
        raise ValueError(f"{path}: its weights do not fit this network ({exc})") from None


def average_checkpoints(states: list[dict], names: list[str]) -> dict:
    """One checkpoint whose weights are the element-wise mean of ``states``' EMA weights.

    Averaging helps only for runs that share one starting point (a model and the runs
    fine-tuned from it); the networks must agree in kind, size and classes, which fixes
    every tensor's shape. Integer buffers (BatchNorm step counters) come from the first
    checkpoint. The result holds the first checkpoint's config and epoch, the config
    names of all of them (``averaged_from``, which the export writes into the model's
    training metadata) and no optimizer state: it can be exported, not resumed.

    Args:
        states: checkpoints read by ``load_checkpoint``, at least two.
        names: a name per checkpoint for the error messages (e.g. its path).
    """
    if len(states) < 2:
        raise ValueError("averaging needs at least two checkpoints")
    first = _network_identity(states[0])
    for state, name in zip(states[1:], names[1:], strict=True):
        if _network_identity(state) != first:
            raise ValueError(f"{name}: a different network or classes than {names[0]}")
    averaged = {
        key: torch.stack([s["ema"][key] for s in states]).mean(dim=0)
        if value.is_floating_point()
        else value.clone()
        for key, value in states[0]["ema"].items()
    }
    return {
        "config": states[0]["config"],
        "model": averaged,
        "ema": averaged,
        "epoch": states[0]["epoch"],
        "averaged_from": [checkpoint_config(state).name for state in states],
    }


def _network_identity(state: dict) -> tuple:
    """What two checkpoints must share for their weights to mean the same thing."""
    config = checkpoint_config(state)
    return config.network_config(), tuple(config.obj_ids)
