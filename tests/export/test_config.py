"""Training configs: every value is checked for its type and range, naming file and key."""

from __future__ import annotations

import dataclasses
import types
import typing
from pathlib import Path

import pytest

from bislim6d.export.config import (
    RULES,
    ConfigError,
    TrainConfig,
    check_config,
    config_from_dict,
    load_config,
    read_values,
)
from bislim6d.export.schema import build

REPO_ROOT = Path(__file__).resolve().parents[2]


def field_type(cls: type, path: list[str]) -> object:
    """The declared type at a dotted path of dataclass fields (through lists)."""
    hint: object = cls
    for name in path:
        while typing.get_origin(hint) in (list, typing.Union, types.UnionType):
            hint = next(a for a in typing.get_args(hint) if a is not type(None))
        assert dataclasses.is_dataclass(hint), f"{name} is below a non-dataclass"
        hint = typing.get_type_hints(hint)[name]
    return hint


@pytest.mark.parametrize("key", sorted(RULES))
def test_every_rule_names_a_config_field(key: str) -> None:
    field_type(TrainConfig, key.split("."))


@pytest.fixture
def config_file(tmp_path: Path) -> Path:
    (tmp_path / "data").mkdir()
    path = tmp_path / "c.yaml"
    path.write_text("name: c\ninput_size: [64, 96]\nobj_ids: [3]\ndata:\n  train: [{root: data}]\n")
    return path


def test_values_become_the_declared_types(config_file: Path) -> None:
    config = load_config(config_file, ("augment.scale=[1, 2]", "schedule.lr=1", "anchors=null"))
    assert config.input_size == (64, 96) and config.augment.scale == (1.0, 2.0)
    assert isinstance(config.schedule.lr, float) and config.class_names == ["obj_000003"]
    # YAML 1.1 reads 1e-4 (no decimal point) as a string; a number field takes it
    assert load_config(config_file, ("schedule.lr=1e-4",)).schedule.lr == 1e-4
    assert config.data.train[0].root == str(config_file.parent / "data")


def test_a_checkpoint_config_round_trips(config_file: Path) -> None:
    config = load_config(config_file)
    assert config_from_dict(config.to_dict()) == config


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ("schedule.workers=-1", "schedule.workers = -1: must be >= 0"),
        ("schedule.epochs=2.5", "schedule.epochs: expected an integer, got 2.5"),
        ("schedule.epochs=true", "schedule.epochs: expected an integer, got True"),
        ("schedule.lr=fast", "schedule.lr: expected a number, got 'fast'"),
        ("data.train=[{weight: 1}]", "data.train[0].root is required"),
        ("data.train=[{root: data, weight: 0}]", "data.train[0].weight = 0.0: must be > 0"),
        ("data.val={root: data, extra: 1}", "unknown key 'data.val.extra'"),
        ("augment=3", "augment: expected a mapping, got 3"),
        ("name=../up", "name = '../up': must be a plain folder name"),
        ("anchors=[[[10, 12]], [[5, 6], [7, 8]]]", "per stride the same number"),
        ("schedule.device=gpu", "auto, cpu, cuda or cuda:N"),
        ("crop_size=[96, 64]", "crop_size [96, 64] is larger than input_size [64, 96]"),
        ("schedule.amp=fp32", "auto, bf16, fp16 or off"),
        ("schedule.amp=off", "YAML reads off, on, yes and no as booleans; quote the word"),
    ],
)
def test_bad_values_are_refused_with_the_key(config_file: Path, override: str, message: str):
    with pytest.raises(ConfigError) as error:
        load_config(config_file, (override,))
    assert str(error.value).startswith(f"{config_file}: ") and message in str(error.value)


@pytest.mark.parametrize(
    "path",
    sorted((REPO_ROOT / "configs").rglob("*.yaml")),
    ids=lambda p: str(p.relative_to(REPO_ROOT)),
)
def test_the_shipped_configs_are_valid(path: Path) -> None:
    """Types and ranges only: their data lives outside the repository."""
    check_config(build(TrainConfig, read_values(path), str(path)), str(path))
