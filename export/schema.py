"""Dataclasses built from plain YAML/TOML values, each value checked against its field's type.

``build(cls, values, source)`` accepts exactly the fields of ``cls`` (those without a
default are required), turns lists into the tuples its fields declare, recurses into
nested dataclasses and lists of them, and refuses anything else with one ``ConfigError``
that names the file, the dotted key and what was expected.
"""

from __future__ import annotations

import dataclasses
import math
import re
import types
import typing

from bislim6d.runtime.errors import Bislim6dError

_NAMES = {bool: "true or false", int: "an integer", float: "a number", str: "a string"}
#: exponent numbers without a decimal point (1e-4), which YAML 1.1 reads as strings
_EXPONENT_NUMBER = re.compile(r"[+-]?\d+[eE][+-]?\d+")


class ConfigError(Bislim6dError, ValueError):
    """A training configuration value that cannot be used; names the file and the key."""


def join(key: str, name: str) -> str:
    """``a.b`` + ``c`` -> ``a.b.c`` (the root key is "")."""
    return f"{key}.{name}" if key else name


def describe(hint: object) -> str:
    """What a value of type ``hint`` looks like, in words, for error messages."""
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin in (types.UnionType, typing.Union):
        return " or ".join("null" if a is type(None) else describe(a) for a in args)
    if dataclasses.is_dataclass(hint):
        return "a mapping"
    if origin is tuple:
        return f"a list of {len(args)}: [{', '.join(describe(a) for a in args)}]"
    if origin is list:
        return f"a list of {describe(args[0])}"
    return _NAMES.get(hint, str(hint))


def build(cls: type, values: object, source: str, key: str = "") -> object:
    """An instance of the dataclass ``cls`` from the mapping ``values``.

    Args:
        cls: the dataclass.
        values: its fields' values (None: all defaults).
        source: what the values came from (a file name), first in every error.
        key: the dotted key of ``values`` within the source ("" at the top).
    """
    if values is None:
        values = {}
    if not isinstance(values, dict):
        raise ConfigError(f"{source}: {key or 'the file'}: expected a mapping, got {values!r}")
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
    unknown = sorted(set(values) - set(fields), key=str)
    if unknown:
        raise ConfigError(
            f"{source}: unknown key {join(key, str(unknown[0]))!r}; "
            f"known here: {', '.join(sorted(fields))}"
        )
    required = [
        name
        for name, f in fields.items()
        if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING
    ]
    for name in required:
        if name not in values:
            raise ConfigError(f"{source}: {join(key, name)} is required")
    hints = typing.get_type_hints(cls)
    kwargs = {
        name: convert(value, hints[name], source, join(key, name)) for name, value in values.items()
    }
    try:
        return cls(**kwargs)
    except (TypeError, ValueError) as exc:  # the dataclass's own checks (__post_init__)
        raise ConfigError(f"{source}: {key or 'config'}: {exc}") from None


def convert(value: object, hint: object, source: str, key: str) -> object:
    """``value`` as the type ``hint`` (lists become tuples where declared), else ConfigError."""
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin in (types.UnionType, typing.Union):
        if value is None and type(None) in args:
            return None
        options = [a for a in args if a is not type(None)]
        if len(options) == 1:
            return convert(value, options[0], source, key)
    elif dataclasses.is_dataclass(hint):
        return build(hint, value, source, key)
    elif origin in (tuple, list) and isinstance(value, (list, tuple)):
        if origin is list:
            return [convert(v, args[0], source, f"{key}[{i}]") for i, v in enumerate(value)]
        if len(value) == len(args):
            items = zip(value, args, strict=True)
            return tuple(convert(v, a, source, f"{key}[{i}]") for i, (v, a) in enumerate(items))
    elif hint in _NAMES:
        if _is_a(value, hint):
            return float(value) if hint is float else value
        if hint is float and isinstance(value, str) and _EXPONENT_NUMBER.fullmatch(value):
            return float(value)
        if hint is str and isinstance(value, bool):
            raise ConfigError(
                f"{source}: {key}: expected a string, got {value!r}: YAML reads off, on, yes "
                "and no as booleans; quote the word (e.g. 'off')"
            )
    else:
        return value  # a type this schema does not check
    raise ConfigError(f"{source}: {key}: expected {describe(hint)}, got {value!r}")


def _is_a(value: object, hint: type) -> bool:
    """isinstance for config scalars: bools are not numbers, numbers must be finite."""
    if isinstance(value, bool) or hint is bool:
        return isinstance(value, bool) and hint is bool
    if hint is float:
        return isinstance(value, (int, float)) and math.isfinite(value)
    return isinstance(value, hint)
