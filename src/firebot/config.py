"""Helpers for the per-component config dataclasses: strict loading and JSON round trips."""

from __future__ import annotations

import dataclasses
import types
import typing
from typing import Any, TypeVar

T = TypeVar("T")


def _check_type(name: str, value: Any, annotation: Any) -> Any:
    origin = typing.get_origin(annotation)
    if annotation is float and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if annotation in (int, float, str, bool):
        if not isinstance(value, annotation) or (annotation is int and isinstance(value, bool)):
            raise TypeError(
                f"config field {name!r} must be {annotation.__name__}, got {type(value).__name__}"
            )
        return value
    if origin in (tuple, list) and isinstance(value, (list, tuple)):
        return tuple(value) if origin is tuple else list(value)
    if origin in (typing.Union, types.UnionType):
        for arg in typing.get_args(annotation):
            if arg is type(None) and value is None:
                return None
            try:
                return _check_type(name, value, arg)
            except TypeError:
                continue
        raise TypeError(f"config field {name!r} has the wrong type {type(value).__name__}")
    return value


def from_dict(cls: type[T], data: dict[str, Any]) -> T:
    """Build config ``cls`` from a dict: unknown keys and wrong types fail with the field named."""
    if not dataclasses.is_dataclass(cls):
        raise TypeError(f"{cls!r} is not a dataclass")
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - set(fields))
    if unknown:
        raise ValueError(
            f"unknown {cls.__name__} field(s) {unknown}; known fields: {sorted(fields)}"
        )
    hints = typing.get_type_hints(cls)
    kwargs = {k: _check_type(k, v, hints[k]) for k, v in data.items()}
    return cls(**kwargs)


def with_overrides(config: T, overrides: dict[str, Any], what: str = "option") -> T:
    """``config`` with some fields replaced; a TypeError naming unknown fields."""
    if not overrides:
        return config
    known = {f.name for f in dataclasses.fields(config)}
    unknown = sorted(set(overrides) - known)
    if unknown:
        raise TypeError(f"unknown {what}(s) {unknown}; known: {sorted(known)}")
    return dataclasses.replace(config, **overrides)


def to_dict(config: Any) -> dict[str, Any]:
    return dataclasses.asdict(config)
