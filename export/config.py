"""Training configuration: one YAML (or TOML) file, with ``key.sub=value`` overrides.

Relative paths in ``data`` are resolved against the config file's folder, and
environment variables (``$BISLIM6D_SHARED``) are expanded.
"""

from __future__ import annotations

import dataclasses
import os
import re
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import tomllib
import yaml

from .augment import AugmentConfig
from .data import DataSource
from .loss import LossConfig
from .nn.model import NetworkConfig
from .schema import ConfigError, build, join

#: the layouts ``schedule.memory_format`` may name
MEMORY_FORMATS = ("channels_last", "contiguous")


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
    #: pretrained backbones: its stem and first N blocks are held still (-1: all of it)
    freeze_blocks: int = 0
    #: epoch from which the frozen blocks train too (None: frozen for the whole run)
    unfreeze_epoch: int | None = None
    #: mixed precision: auto (bf16 on CUDA and on CPUs with AMX), bf16, fp16 (CUDA), off
    #: (quoted in YAML: 'off'; unquoted, YAML reads it as false)
    amp: str = "auto"
    #: memory layout of the network's activations and weights while training:
    #: channels_last (NHWC; oneDNN's and cuDNN's fast layout) or contiguous (NCHW)
    memory_format: str = "channels_last"
    #: train with the INT8 export's rounding simulated (export/fake_quant.py), for a
    #: network that is to ship as INT8; the checkpoint stays fp32
    quantization_aware: bool = False
    #: under torchrun on GPUs: BatchNorm statistics over all processes' batches
    sync_bn: bool = False
    #: every BatchNorm normalises with its running statistics, which stay as loaded (its
    #: scale and shift still train): training computes what inference computes. For
    #: fine-tunes of an exported model (init: FILE.onnx), whose folded BatchNorms drift
    #: from the loaded model as batch statistics move them (benchmarks/results/fixed_batchnorm.md)
    fixed_batchnorm: bool = False


@dataclass
class TrainConfig:
    """Everything ``bislim6d train`` needs."""

    name: str = "exp"
    network: str = "bislim"
    size: str = "n"
    #: cspdarknet or densenet (trained from scratch) or efficientnet-lite0/1/2 (ImageNet
    #: weights); null: the network's default (densenet for smo, else cspdarknet)
    backbone: str | None = None
    input_size: tuple[int, int] = (416, 416)
    #: start a pretrained backbone from its ImageNet weights (unless init or resume)
    pretrained: bool = True
    #: train on (H, W) windows of the input at its scale (cheaper steps), None: whole input
    crop_size: tuple[int, int] | None = None
    anchors: list[list[tuple[float, float]]] | None = None
    class_names: list[str] = field(default_factory=list)
    obj_ids: list[int] = field(default_factory=list)
    data: DataConfig = field(default_factory=DataConfig)
    augment: AugmentConfig = field(default_factory=AugmentConfig)
    loss: LossConfig = field(default_factory=LossConfig)
    schedule: ScheduleConfig = field(default_factory=ScheduleConfig)
    out: str = "runs/train"
    #: a bislim6d ONNX model or training checkpoint (.pt, its EMA weights) of the same
    #: network to start from (fine-tuning), else None; one without direct channels may
    #: start a network with them (the new channels start from their initialisation)
    init: str | None = None
    #: add direct pose channels (rotation and depth, runtime/direct.py) to the heads
    direct_pose: bool = False
    #: silu, relu or hardswish: the activation wherever the network has SiLU (relu
    #: quantises to INT8 best: onnxruntime fuses it into the quantised conv)
    activation: str = "silu"

    def network_config(self) -> NetworkConfig:
        num_anchors = 1 if self.anchors is None else len(self.anchors[0])
        return NetworkConfig(
            self.network, self.size, len(self.obj_ids), num_anchors, self.backbone,
            self.direct_pose, self.activation,
        )  # fmt: skip

    @property
    def train_size(self) -> tuple[int, int]:
        """(H, W) of the training samples: the crop if any, else the whole input."""
        return tuple(self.crop_size or self.input_size)

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


def _is_positive(v) -> bool:
    return v > 0


def _is_non_negative(v) -> bool:
    return v >= 0


def _is_fraction(v) -> bool:
    return 0 <= v <= 1


def _is_decay(v) -> bool:
    return 0 <= v < 1


def _is_range(v) -> bool:
    return 0 < v[0] <= v[1]


def _all_non_negative(v) -> bool:
    return all(x >= 0 for x in v)


def _is_input_size(v) -> bool:
    return all(side > 0 and side % 32 == 0 for side in v)


def _is_crop_size(v) -> bool:
    return v is None or _is_input_size(v)


def _is_epoch_or_none(v) -> bool:
    return v is None or v >= 0


def _is_folder_name(v: str) -> bool:
    return v not in ("", ".", "..") and "/" not in v and "\\" not in v


def _are_obj_ids(v: list[int]) -> bool:
    return all(o > 0 for o in v) and len(set(v)) == len(v)


def _are_anchors(v: list | None) -> bool:
    return v is None or (
        len(v) > 0
        and all(len(stride) == len(v[0]) > 0 for stride in v)
        and all(w > 0 and h > 0 for stride in v for w, h in stride)
    )


def _is_device(v: str) -> bool:
    return v in ("auto", "cpu") or re.fullmatch(r"cuda(:\d+)?", v) is not None


#: dotted key (list items: the list's key) -> (check, what a valid value is)
RULES: dict[str, tuple[Callable[[Any], bool], str]] = {
    "name": (_is_folder_name, "a plain folder name"),
    "input_size": (_is_input_size, "[H, W], positive multiples of 32 (the coarsest stride)"),
    "crop_size": (_is_crop_size, "null or [H, W], positive multiples of 32"),
    "anchors": (_are_anchors, "per stride the same number of positive [w, h] pairs"),
    "obj_ids": (_are_obj_ids, "distinct positive BOP object ids"),
    "data.train.weight": (_is_positive, "> 0"),
    "data.min_visib": (_is_fraction, "in [0, 1]"),
    "augment.rotation_deg": (_is_non_negative, ">= 0"),
    "augment.tilt_deg": (_is_non_negative, ">= 0"),
    "augment.scale": (_is_range, "[MIN, MAX] with 0 < MIN <= MAX"),
    "augment.shift": (_is_non_negative, ">= 0"),
    "augment.hsv": (_all_non_negative, "three gains >= 0"),
    "augment.blur_p": (_is_fraction, "a probability in [0, 1]"),
    "augment.noise_p": (_is_fraction, "a probability in [0, 1]"),
    "augment.noise_sigma": (_is_non_negative, ">= 0"),
    "augment.occluder_p": (_is_fraction, "a probability in [0, 1]"),
    "augment.occluder_size": (_is_range, "[MIN, MAX] with 0 < MIN <= MAX"),
    "loss.l_pt": (_is_non_negative, ">= 0"),
    "loss.l_conf": (_is_non_negative, ">= 0"),
    "loss.l_cls": (_is_non_negative, ">= 0"),
    "loss.l_ciou": (_is_non_negative, ">= 0"),
    "loss.l_depth": (_is_non_negative, ">= 0"),
    "loss.l_rot": (_is_non_negative, ">= 0"),
    "loss.l_magic": (_is_non_negative, ">= 0"),
    "loss.w_obj": (_is_non_negative, ">= 0"),
    "loss.w_noobj": (_is_non_negative, ">= 0"),
    "loss.alpha": (_is_positive, "> 0"),
    "loss.d_th_fraction": (_is_positive, "> 0"),
    "loss.iou_blend": (_is_fraction, "in [0, 1]"),
    "loss.conf_warmup_epochs": (_is_non_negative, ">= 0"),
    "loss.fiou_weights": (_all_non_negative, "three weights >= 0"),
    "schedule.epochs": (_is_positive, "at least 1"),
    "schedule.epoch_size": (_is_positive, "at least 1"),
    "schedule.batch_size": (_is_positive, "at least 1"),
    "schedule.optimizer": (lambda v: v in ("adamw", "sgd"), "adamw or sgd"),
    "schedule.lr": (_is_positive, "> 0"),
    "schedule.weight_decay": (_is_non_negative, ">= 0"),
    "schedule.momentum": (_is_decay, "in [0, 1)"),
    "schedule.warmup_epochs": (_is_non_negative, ">= 0"),
    "schedule.final_lr_fraction": (_is_fraction, "in [0, 1]"),
    "schedule.ema_decay": (_is_decay, "in [0, 1)"),
    "schedule.grad_clip": (_is_positive, "> 0"),
    "schedule.workers": (_is_non_negative, ">= 0"),
    "schedule.threads": (_is_non_negative, ">= 0 (0: all cores)"),
    "schedule.seed": (_is_non_negative, ">= 0"),
    "schedule.val_every": (_is_positive, "at least 1"),
    "schedule.device": (_is_device, "auto, cpu, cuda or cuda:N"),
    "schedule.freeze_blocks": (lambda v: v >= -1, ">= -1 (-1: the whole backbone)"),
    "schedule.unfreeze_epoch": (_is_epoch_or_none, "null or >= 0"),
    "schedule.amp": (lambda v: v in ("auto", "bf16", "fp16", "off"), "auto, bf16, fp16 or off"),
    "schedule.memory_format": (lambda v: v in MEMORY_FORMATS, " or ".join(MEMORY_FORMATS)),
}


def _values_at(node: object, path: list[str], key: str = "") -> Iterator[tuple[str, object]]:
    """(dotted key, value) of every value at ``path`` below ``node``, through lists."""
    if not path:
        yield key, node
    elif isinstance(node, list):
        for i, item in enumerate(node):
            yield from _values_at(item, path, f"{key}[{i}]")
    elif node is not None:
        yield from _values_at(getattr(node, path[0]), path[1:], join(key, path[0]))


def check_config(config: TrainConfig, source: str) -> None:
    """Refuse values out of range (RULES) and classes that do not line up, naming the key."""
    for rule_key, (is_valid, valid) in RULES.items():
        for key, value in _values_at(config, rule_key.split(".")):
            if not is_valid(value):
                raise ConfigError(f"{source}: {key} = {value!r}: must be {valid}")
    if not config.obj_ids:
        raise ConfigError(f"{source}: obj_ids (the classes' BOP object ids) must be given")
    if config.crop_size is not None and any(
        c > i for c, i in zip(config.crop_size, config.input_size, strict=True)
    ):
        raise ConfigError(
            f"{source}: crop_size {list(config.crop_size)} is larger than "
            f"input_size {list(config.input_size)}"
        )
    if config.class_names and len(config.class_names) != len(config.obj_ids):
        raise ConfigError(
            f"{source}: class_names has {len(config.class_names)} names "
            f"for {len(config.obj_ids)} obj_ids"
        )
    try:
        config.network_config()
    except ValueError as exc:
        raise ConfigError(f"{source}: {exc}") from None


def config_from_dict(values: dict, source: str = "checkpoint config") -> TrainConfig:
    """Rebuild a TrainConfig from ``TrainConfig.to_dict()`` output (paths already resolved)."""
    config = build(TrainConfig, values, source)
    check_config(config, source)
    return config


def apply_override(values: dict, override: str) -> None:
    """Apply ``a.b.c=value`` (value parsed as YAML) to a nested dict, in place."""
    key, sep, text = override.partition("=")
    parts = key.strip().split(".")
    if not sep or not all(parts):
        raise ConfigError(f"--set {override!r}: expected KEY=VALUE, e.g. schedule.epochs=10")
    node = values
    for depth, part in enumerate(parts[:-1]):
        node = node.setdefault(part, {})
        if node is None:
            node = values[part] = {}
        if not isinstance(node, dict):
            section = ".".join(parts[: depth + 1])
            raise ConfigError(f"--set {override!r}: {section} is a value, not a section")
    try:
        node[parts[-1]] = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ConfigError(f"--set {override!r}: not a YAML value ({_problem(exc)})") from None


def _problem(exc: Exception) -> str:
    """A parser's error in one line, with the line and column for YAML."""
    mark = getattr(exc, "problem_mark", None)
    if isinstance(exc, yaml.MarkedYAMLError) and mark is not None:
        return f"{exc.problem} (line {mark.line + 1}, column {mark.column + 1})"
    return " ".join(str(exc).split())


def _resolve(path: str | None, base: Path) -> str | None:
    if path is None:
        return None
    expanded = Path(os.path.expandvars(os.path.expanduser(path)))
    return str(expanded if expanded.is_absolute() else (base / expanded).resolve())


def read_values(path: Path) -> dict:
    """The mapping in a YAML or TOML (``.toml``) config file."""
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{path}: cannot read the config ({exc})") from None
    try:
        values = tomllib.loads(text) if path.suffix == ".toml" else yaml.safe_load(text)
    except (yaml.YAMLError, tomllib.TOMLDecodeError) as exc:
        raise ConfigError(f"{path}: not valid {_format(path)}: {_problem(exc)}") from None
    if values is None:
        return {}
    if not isinstance(values, dict):
        raise ConfigError(f"{path}: expected a mapping of config keys, got {values!r}")
    return values


def _format(path: Path) -> str:
    return "TOML" if path.suffix == ".toml" else "YAML"


def _check_paths(config: TrainConfig, source: str) -> None:
    """The data, occluder and init paths exist (before any work is started)."""
    sources = [(f"data.train[{i}]", s) for i, s in enumerate(config.data.train)]
    if config.data.val is not None:
        sources.append(("data.val", config.data.val))
    if not config.data.train:
        raise ConfigError(f"{source}: data.train lists no dataset to train from")
    for key, data in sources:
        if not Path(data.root).is_dir():
            raise ConfigError(f"{source}: {key}.root: {data.root}: no such folder")
        if data.split_file is not None and not Path(data.split_file).is_file():
            raise ConfigError(f"{source}: {key}.split_file: {data.split_file}: no such file")
    if config.data.occluders is not None and not Path(config.data.occluders).is_dir():
        raise ConfigError(f"{source}: data.occluders: {config.data.occluders}: no such folder")
    if config.init is not None and not Path(config.init).is_file():
        raise ConfigError(f"{source}: init: {config.init}: no such file")


def load_config(path: str | Path | None, overrides: tuple[str, ...] = ()) -> TrainConfig:
    """Read a YAML/TOML config, apply overrides, resolve data paths, validate.

    Raises:
        ConfigError: naming the file and the key, for an unreadable or malformed file, an
            unknown key, a value of the wrong type or out of range, or a missing path.
    """
    values: dict = {}
    base = Path.cwd()
    if path is not None:
        path = Path(path)
        values = read_values(path)
        base = path.resolve().parent
    for override in overrides:
        apply_override(values, override)
    source = str(path or "config")
    config = build(TrainConfig, values, source)
    for data in [*config.data.train, *([config.data.val] if config.data.val else [])]:
        data.root = _resolve(data.root, base)
        data.split_file = _resolve(data.split_file, base)
    config.data.occluders = _resolve(config.data.occluders, base)
    config.init = _resolve(config.init, base)
    check_config(config, source)
    _check_paths(config, source)
    if not config.class_names:
        config.class_names = [f"obj_{o:06d}" for o in config.obj_ids]
    return config
