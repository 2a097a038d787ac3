"""Training configuration: one YAML (or TOML) file, with ``key.sub=value`` overrides.

Relative paths in ``data`` are resolved against the config file's folder, and
environment variables (``$BISLIM6D_SHARED``) are expanded.
"""

from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass, field
from pathlib import Path

import tomllib
import yaml

from .augment import AugmentConfig
from .data import DataSource
from .loss import LossConfig
from .nn.model import NetworkConfig


@dataclass
class DataConfig:
    """Where samples come from."""

    train: list[DataSource] = field(default_factory=list)
    val: DataSource | None = None
    occluders: str | None = None  # folder of photos to cut occluders from
    min_visib: float = 0.1


@dataclass
class ScheduleConfig:
    """Optimiser and schedule: warm-up then cosine decay (BiSlim-6D), EMA, clipping."""

    epochs: int = 30
    epoch_size: int = 2000  # samples drawn per epoch (weighted across sources)
    batch_size: int = 16
    optimizer: str = "adamw"  # adamw | sgd
    lr: float = 2e-3
    weight_decay: float = 5e-4
    momentum: float = 0.937
    warmup_epochs: float = 3.0
    final_lr_fraction: float = 0.05
    ema_decay: float = 0.999
    grad_clip: float = 10.0
    workers: int = 1
    threads: int = 0  # torch threads; 0 = all cores
    seed: int = 0
    val_every: int = 1
    device: str = "auto"  # auto | cpu | cuda


@dataclass
class TrainConfig:
    """Everything ``bislim6d train`` needs."""

    name: str = "exp"
    network: str = "bislim"
    size: str = "n"
    input_size: tuple[int, int] = (416, 416)
    anchors: list[list[tuple[float, float]]] | None = None
    class_names: list[str] = field(default_factory=list)
    obj_ids: list[int] = field(default_factory=list)
    data: DataConfig = field(default_factory=DataConfig)
    augment: AugmentConfig = field(default_factory=AugmentConfig)
    loss: LossConfig = field(default_factory=LossConfig)
    schedule: ScheduleConfig = field(default_factory=ScheduleConfig)
    out: str = "runs/train"
    #: a bislim6d ONNX model of the same network to start from (fine-tuning), else None
    init: str | None = None

    def network_config(self) -> NetworkConfig:
        num_anchors = 1 if self.anchors is None else len(self.anchors[0])
        return NetworkConfig(self.network, self.size, len(self.obj_ids), num_anchors)

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


_NESTED = {
    "data": DataConfig,
    "augment": AugmentConfig,
    "loss": LossConfig,
    "schedule": ScheduleConfig,
}


def _build(cls: type, values: dict, where: str) -> object:
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = set(values) - names
    if unknown:
        raise ValueError(f"{where}: unknown keys {sorted(unknown)}; known: {sorted(names)}")
    kwargs = {}
    for key, value in values.items():
        if cls is TrainConfig and key in _NESTED:
            value = _build(_NESTED[key], value or {}, f"{where}.{key}")
        elif cls is DataConfig and key == "train":
            value = [_build(DataSource, v, f"{where}.train") for v in value]
        elif cls is DataConfig and key == "val" and value is not None:
            value = _build(DataSource, value, f"{where}.val")
        elif isinstance(value, list) and key in (
            "input_size",
            "scale",
            "hsv",
            "occluder_size",
            "fiou_weights",
        ):
            value = tuple(value)
        kwargs[key] = value
    return cls(**kwargs)


def config_from_dict(values: dict) -> TrainConfig:
    """Rebuild a TrainConfig from ``TrainConfig.to_dict()`` output (paths already resolved)."""
    return _build(TrainConfig, values, "checkpoint config")


def apply_override(values: dict, override: str) -> None:
    """Apply ``a.b.c=value`` (value parsed as YAML) to a nested dict, in place."""
    key, sep, text = override.partition("=")
    if not sep:
        raise ValueError(f"override {override!r} is not KEY=VALUE")
    *parents, leaf = key.strip().split(".")
    node = values
    for p in parents:
        node = node.setdefault(p, {})
    node[leaf] = yaml.safe_load(text)


def _resolve(path: str | None, base: Path) -> str | None:
    if path is None:
        return None
    expanded = Path(os.path.expandvars(os.path.expanduser(path)))
    return str(expanded if expanded.is_absolute() else (base / expanded).resolve())


def load_config(path: str | Path | None, overrides: tuple[str, ...] = ()) -> TrainConfig:
    """Read a YAML/TOML config, apply overrides, resolve data paths, validate."""
    values: dict = {}
    base = Path.cwd()
    if path is not None:
        path = Path(path)
        text = path.read_text()
        values = tomllib.loads(text) if path.suffix == ".toml" else (yaml.safe_load(text) or {})
        base = path.resolve().parent
    for override in overrides:
        apply_override(values, override)
    config = _build(TrainConfig, values, str(path or "config"))
    for source in [*config.data.train, *([config.data.val] if config.data.val else [])]:
        source.root = _resolve(source.root, base)
        source.split_file = _resolve(source.split_file, base)
    config.data.occluders = _resolve(config.data.occluders, base)
    config.init = _resolve(config.init, base)
    if not config.obj_ids:
        raise ValueError(f"{path}: obj_ids (the classes' BOP object ids) must be given")
    if config.class_names and len(config.class_names) != len(config.obj_ids):
        raise ValueError(f"{path}: class_names and obj_ids differ in length")
    if not config.class_names:
        config.class_names = [f"obj_{o:06d}" for o in config.obj_ids]
    return config
