"""Checkpoints: atomic save, load, and the model they hold."""

from __future__ import annotations

from pathlib import Path

import torch

from .config import TrainConfig, config_from_dict
from .nn.model import PoseNet


def save_checkpoint(state: dict, path: Path) -> None:
    """torch.save to a temporary file, then rename: an interrupted save never corrupts."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    torch.save(state, tmp)
    tmp.replace(path)


def load_checkpoint(path: str | Path) -> dict:
    """Read a checkpoint written by ``bislim6d train``; clear error if it is not one."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: checkpoint not found")
    try:
        state = torch.load(path, map_location="cpu", weights_only=False)
    except Exception as exc:  # torch raises many types for a bad file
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
