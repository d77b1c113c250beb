"""Typed values from a scenario's TOML tables, and the helpers of its cross-field checks.

A section is built from its valid keys (each coerced to the field's type: finite floats,
integers, booleans, strings, per-joint tuples) and every problem of the others is collected;
the check helpers raise `ScenarioError` naming the key.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import sys
import types
import typing
from typing import Any, Union, get_args, get_origin

import numpy as np
from numpy.typing import NDArray

from pegasus.errors import ScenarioError
from pegasus.scenario_tools import did_you_mean

if sys.version_info >= (3, 11):
    pass
else:  # pragma: no cover
    pass
from pegasus.scenario.sections import _toml_key

FloatArray = NDArray[np.float64]

@functools.cache
def _section_fields(cls: type) -> tuple[dict[str, Any], dict[str, str]]:
    """The type hints of a section's dataclass and its TOML keys -> field names (once)."""
    hints = typing.get_type_hints(cls)
    return hints, {_toml_key(f.name): f.name for f in dataclasses.fields(cls)}


def _parse_section(cls: type, value: Any, where: str) -> tuple[Any, list[str]]:
    """The section built from its valid keys, and the problems of the others."""
    if not isinstance(value, dict):
        raise ScenarioError(f"{where} must be a table of keys, got {type(value).__name__}")
    hints, fields = _section_fields(cls)
    kwargs = {}
    problems = []
    for key, raw in value.items():
        if key not in fields:
            problems.append(
                f"{where}: unknown key {key!r}{did_you_mean(key, fields)}; valid keys: "
                f"{', '.join(fields)}"
            )
            continue
        name = fields[key]
        try:
            kwargs[name] = _coerce(raw, hints[name], f"{where} {key}")
        except ScenarioError as exc:
            problems.append(str(exc))
    return cls(**kwargs), problems


def _coerce(raw: Any, tp: Any, where: str) -> Any:
    origin = get_origin(tp)
    if origin in (Union, types.UnionType):
        args = [a for a in get_args(tp) if a is not type(None)]
        # a list for "float | tuple[float, ...]" (one value or one per axis): the tuple
        lists = [a for a in args if get_origin(a) is tuple]
        if isinstance(raw, list | tuple) and lists:
            return _coerce(raw, lists[0], where)
        return _coerce(raw, args[0], where)
    if origin is tuple:
        if not isinstance(raw, list | tuple):
            raw = [raw]
        (elem, _) = get_args(tp)
        return tuple(_coerce(x, elem, where) for x in raw)
    if tp is float:
        if isinstance(raw, bool) or not isinstance(raw, int | float):
            raise ScenarioError(f"{where} must be a number, got {raw!r:.40}")
        try:
            x = float(raw)
        except OverflowError:  # an integer of hundreds of digits
            raise ScenarioError(
                f"{where} is an integer of {len(str(abs(raw)))} digits, beyond any float; "
                "give a number below 1e308"
            ) from None
        if not math.isfinite(x):
            raise ScenarioError(f"{where} must be finite, got {raw!r}")
        return x
    if tp is int:
        if isinstance(raw, bool) or not isinstance(raw, int):
            raise ScenarioError(f"{where} must be an integer, got {raw!r}")
        return raw
    if tp is bool:
        if not isinstance(raw, bool):
            raise ScenarioError(f"{where} must be true or false, got {raw!r}")
        return raw
    if tp is str:
        if not isinstance(raw, str):
            raise ScenarioError(f"{where} must be a string, got {raw!r}")
        return raw
    raise ScenarioError(f"{where}: unsupported type {tp}")  # pragma: no cover


def _choice(key: str, value: str, options: tuple[str, ...]) -> None:
    if value not in options:
        raise ScenarioError(
            f"{key} = {value!r} is not valid{did_you_mean(value, options)}; choose one of "
            f"{', '.join(options)}"
        )


def _require(ok: bool, message: str) -> None:
    if not ok:
        raise ScenarioError(message)


MAX_CONTROL_SAMPLES = 1e9  # a run longer than this is a typo, not an experiment
MAX_GAMMA = 1e12  # the H-infinity search bound (gamma**2 must not overflow)


def _sample_budget(key: str, duration: float, rate: float) -> None:
    samples = duration * rate
    if not samples <= MAX_CONTROL_SAMPLES:
        raise ScenarioError(
            f"{key} = {duration!r} s at simulation.control_rate_hz = {rate!r} Hz is "
            f"{samples:.3g} control samples (more than {MAX_CONTROL_SAMPLES:.0e}); shorten the "
            "run or lower the rate"
        )


def _positive(key: str, value: float) -> None:
    if not (math.isfinite(value) and value > 0):
        raise ScenarioError(f"{key} must be a finite number > 0, got {value!r}")
