r"""Sweep specs: the TOML file, its parameters and the points they expand to.

:func:`load_sweep_spec` reads a ``[sweep]`` / ``[overrides]`` / ``[parameters]`` file
(the format is in :mod:`pegasus.study.sweep`), :class:`ParamSpec` is one swept field (values
or a range), :class:`SweepSpec` the whole spec, expanded lazily into :class:`RunPoint`\ s
(grid or seeded random draws) each with its stable :func:`run_id`.
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
import math
import sys
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from pegasus.errors import (
    ScenarioError,
)
from pegasus.scenario import CONTROLLERS, MODES, Scenario, load_scenario
from pegasus.study import _rows

__all__ = [
    "SpecError",
    "ParamSpec",
    "RunPoint",
    "SweepSpec",
    "check_field",
    "load_sweep_spec",
    "run_id",
    "scenario_fields",
]


if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib


class SpecError(ScenarioError):
    """A sweep or tuning spec is invalid (unknown field, empty range, low >= high, ...)."""


def scenario_fields() -> dict[str, Any]:
    """Every settable scenario field, ``"section.key"`` -> its type hint (file names)."""
    import typing

    from pegasus.scenario.sections import _section_types, _toml_key

    out: dict[str, Any] = {"name": str, "description": str}
    for sec, cls in _section_types().items():
        hints = typing.get_type_hints(cls)
        for f in dataclasses.fields(cls):
            out[f"{sec}.{_toml_key(f.name)}"] = hints[f.name]
    return out


def check_field(path: str, where: str) -> None:
    """Raise `SpecError` if ``path`` is not a scenario field, listing the section's keys."""
    fields = scenario_fields()
    if path in fields:
        return
    sec = path.split(".")[0]
    keys = [k for k in fields if k.startswith(sec + ".")]
    hint = (
        f"; valid keys of [{sec}]: {', '.join(k.split('.', 1)[1] for k in keys)}"
        if keys
        else (
            f"; valid sections: {', '.join(sorted({k.split('.')[0] for k in fields if '.' in k}))}"
        )
    )
    raise SpecError(f"{where}: unknown scenario field {path!r}{hint}")


def _flatten_table(data: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """``{"controller": {"beta": v}}`` (unquoted dotted TOML keys) -> ``{"controller.beta": v}``."""
    out: dict[str, Any] = {}
    for key, value in data.items():
        path = f"{prefix}{key}"
        if isinstance(value, dict) and not ({"low", "high"} & set(value)):
            out.update(_flatten_table(value, path + "."))
        else:
            out[path] = value
    return out


@dataclass(frozen=True)
class ParamSpec:
    """One swept field: explicit ``values`` or a range ``low``-``high``."""

    path: str
    values: tuple[Any, ...] | None = None
    low: float | None = None
    high: float | None = None
    log: bool = False
    num: int | None = None
    size: int | None = None
    integer: bool = False

    @classmethod
    def parse(cls, path: str, raw: Any, kind: str, where: str) -> ParamSpec:
        """Validate one ``[parameters]`` entry."""
        check_field(path, where)
        if isinstance(raw, list):
            if not raw:
                raise SpecError(f"{where} {path!r}: empty list of values")
            for v in raw:
                _check_value(v, f"{where} {path!r}")
            return cls(path, values=tuple(raw))
        if isinstance(raw, dict):
            allowed = {"low", "high", "log", "num", "size", "integer"}
            unknown = set(raw) - allowed
            if unknown:
                raise SpecError(
                    f"{where} {path!r}: unknown range key(s) {', '.join(sorted(unknown))}; "
                    f"valid: {', '.join(sorted(allowed))}"
                )
            if "low" not in raw or "high" not in raw:
                raise SpecError(f"{where} {path!r}: a range needs both low and high")
            low, high = raw["low"], raw["high"]
            for name, x in (("low", low), ("high", high)):
                if isinstance(x, bool) or not isinstance(x, int | float) or not math.isfinite(x):
                    raise SpecError(f"{where} {path!r}: {name} must be a finite number, got {x!r}")
            if not low < high:
                raise SpecError(
                    f"{where} {path!r}: empty range, low ({low}) must be < high ({high})"
                )
            log = raw.get("log", False)
            integer = raw.get("integer", False)
            for name, x in (("log", log), ("integer", integer)):
                if not isinstance(x, bool):
                    raise SpecError(f"{where} {path!r}: {name} must be true or false, got {x!r}")
            if log and low <= 0:
                raise SpecError(f"{where} {path!r}: log = true needs low > 0, got {low}")
            num = raw.get("num")
            size = raw.get("size")
            for name, x in (("num", num), ("size", size)):
                if x is not None and (isinstance(x, bool) or not isinstance(x, int) or x < 1):
                    raise SpecError(f"{where} {path!r}: {name} must be an integer >= 1, got {x!r}")
            if kind == "grid" and num is None:
                raise SpecError(
                    f"{where} {path!r}: a range in a grid sweep needs num = N (how many values)"
                )
            if kind == "grid" and size is not None:
                raise SpecError(f"{where} {path!r}: size = N is for random sweeps only")
            return cls(path, None, float(low), float(high), log, num, size, integer)
        _check_value(raw, f"{where} {path!r}")
        return cls(path, values=(raw,))

    def grid_values(self) -> list[Any]:
        """The values of a grid axis."""
        if self.values is not None:
            return list(self.values)
        assert self.low is not None and self.high is not None and self.num is not None
        if self.log:
            xs = np.geomspace(self.low, self.high, self.num)
        else:
            xs = np.linspace(self.low, self.high, self.num)
        return [self._cast(float(x)) for x in xs]

    def draw(self, rng: np.random.Generator) -> Any:
        """One random value (a choice among ``values``, or a draw in the range)."""
        if self.values is not None:
            return self.values[int(rng.integers(len(self.values)))]
        assert self.low is not None and self.high is not None
        k = 1 if self.size is None else self.size
        if self.log:
            xs = np.exp(rng.uniform(math.log(self.low), math.log(self.high), k))
        else:
            xs = rng.uniform(self.low, self.high, k)
        vals = [self._cast(float(x)) for x in xs]
        return vals[0] if self.size is None else vals

    def _cast(self, x: float) -> Any:
        return int(round(x)) if self.integer else x


def _check_value(v: Any, where: str) -> None:
    if isinstance(v, list):
        if not v:
            raise SpecError(f"{where}: empty per-joint list")
        for x in v:
            _check_value(x, where)
        return
    if isinstance(v, float) and not math.isfinite(v):
        raise SpecError(f"{where}: values must be finite, got {v!r}")
    if not isinstance(v, int | float | str | bool):
        raise SpecError(f"{where}: unsupported value {v!r}")


@dataclass(frozen=True)
class RunPoint:
    """One run of a sweep: its index, stable id and the scenario changes."""

    index: int
    run_id: str
    params: dict[str, Any]


@dataclass(frozen=True)
class SweepSpec:
    """A validated sweep: base scenario, overrides, parameters and how to expand them."""

    base: Scenario
    parameters: tuple[ParamSpec, ...]
    kind: str = "grid"
    samples: int | None = None
    seed: int = 0
    controller: str | None = None
    mode: str | None = None
    duration_s: float | None = None
    overrides: dict[str, Any] = field(default_factory=dict)
    source: str = "spec"

    @classmethod
    def from_toml(cls, path: str | Path) -> SweepSpec:
        """Read and validate a sweep spec file."""
        p = Path(path)
        return cls.from_dict(_read_toml(p), base_dir=p.parent, source=str(p))

    @classmethod
    def from_dict(
        cls, data: dict[str, Any], *, base_dir: str | Path = ".", source: str = "spec"
    ) -> SweepSpec:
        """Validate a nested dict as read from TOML."""
        _only_keys(data, {"sweep", "parameters", "overrides"}, source)
        sw = data.get("sweep", {})
        if not isinstance(sw, dict):
            raise SpecError(f"{source}: [sweep] must be a table")
        _only_keys(
            sw,
            {"base", "controller", "mode", "duration_s", "kind", "samples", "seed"},
            f"{source}: [sweep]",
        )
        kind = sw.get("kind", "grid")
        if kind not in ("grid", "random"):
            raise SpecError(f"{source}: [sweep] kind = {kind!r}; choose grid or random")
        samples = sw.get("samples")
        if kind == "random":
            if samples is None:
                raise SpecError(f"{source}: [sweep] kind = 'random' needs samples = N")
        if samples is not None and (
            isinstance(samples, bool) or not isinstance(samples, int) or samples < 1
        ):
            raise SpecError(f"{source}: [sweep] samples must be an integer >= 1, got {samples!r}")
        seed = sw.get("seed", 0)
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            raise SpecError(f"{source}: [sweep] seed must be an integer >= 0, got {seed!r}")
        ctrl, mode, duration = _run_options(sw, f"{source}: [sweep]")
        base = _load_base(sw.get("base", "paper"), base_dir, f"{source}: [sweep] base")
        overrides = _parse_overrides(data.get("overrides", {}), f"{source}: [overrides]")
        raw_params = data.get("parameters", {})
        if not isinstance(raw_params, dict) or not raw_params:
            raise SpecError(f"{source}: [parameters] must list at least one scenario field")
        params = tuple(
            ParamSpec.parse(k, v, kind, f"{source}: [parameters]")
            for k, v in _flatten_table(raw_params).items()
        )
        for k in overrides:
            if any(p.path == k for p in params):
                raise SpecError(f"{source}: {k!r} is both in [overrides] and in [parameters]")
        spec = cls(base, params, kind, samples, seed, ctrl, mode, duration, overrides, source)
        _rows.check_sweep_size(spec.count(), source)
        spec.validate_points()
        return spec

    @property
    def scenario(self) -> Scenario:
        """The base scenario with the overrides applied."""
        return self.base.replace(**self.overrides) if self.overrides else self.base

    def context(self) -> dict[str, Any]:
        """What besides the parameters defines a run (part of its id).

        The scenario text, the robot files' bytes and the pegasus version
        (`_rows.inputs_digest`), and the controller, mode and duration overrides.
        """
        return {
            "inputs": _rows.inputs_digest(self.scenario),
            "controller": self.controller,
            "mode": self.mode,
            "duration_s": self.duration_s,
        }

    def count(self) -> int:
        """How many points the spec draws (duplicates included), without building them."""
        if self.kind == "random":
            return int(self.samples or 0)
        return math.prod(
            len(p.values) if p.values is not None else int(p.num or 0) for p in self.parameters
        )

    def iter_points(self) -> Iterator[RunPoint]:
        """The runs, lazily, in index order (grid: cartesian product in the file's order).

        A random sweep draws ``samples`` points from ``numpy.random.default_rng(seed)``,
        parameter by parameter in file order; identical points (possible with choices) are
        run once (the first index is kept).
        """
        combos: Iterable[tuple[Any, ...]]
        if self.kind == "grid":
            combos = itertools.product(*(p.grid_values() for p in self.parameters))
        else:
            rng = np.random.default_rng(self.seed)
            combos = (
                tuple(p.draw(rng) for p in self.parameters) for _ in range(int(self.samples or 0))
            )
        ctx = self.context()
        seen: set[str] = set()
        for combo in combos:
            params = {p.path: v for p, v in zip(self.parameters, combo, strict=True)}
            rid = run_id(params, ctx)
            if rid in seen:
                continue
            seen.add(rid)
            yield RunPoint(len(seen) - 1, rid, params)

    def expand(self) -> list[RunPoint]:
        """`iter_points` as a list."""
        return list(self.iter_points())

    def validate_points(self) -> None:
        """Apply the points to the scenario (no simulation) so bad values fail first.

        Up to `FULL_CHECK` points, every point; beyond, every value of every axis alone (a
        range: its ends) and the first point, so a million-point spec is checked in
        milliseconds; an invalid combination then becomes that run's error row.
        """
        base = self.scenario
        if self.count() <= FULL_CHECK:
            points: Iterable[RunPoint] = self.iter_points()
        else:
            points = itertools.chain(itertools.islice(self.iter_points(), 1), (
                RunPoint(-1, "", {p.path: v})
                for p in self.parameters for v in _axis_probe(p)))
        for pt in points:
            try:
                base.replace(**pt.params)
            except ScenarioError as exc:
                what = f"run {pt.index}" if pt.index >= 0 else "value"
                raise SpecError(
                    f"{self.source}: {what} {_short(pt.params)} is not a valid "
                    f"scenario: {exc}"
                ) from None


FULL_CHECK = 1000  # points validated one by one at load time, at most


def _axis_probe(p: ParamSpec) -> list[Any]:
    """The values of one axis that stand for all of them in a check (a range: its ends)."""
    if p.values is not None:
        return list(p.values)
    assert p.low is not None and p.high is not None
    ends = [p._cast(p.low), p._cast(p.high)]
    return ends if p.size is None else [[x] * p.size for x in ends]


def load_sweep_spec(path: str | Path) -> SweepSpec:
    """`SweepSpec.from_toml`."""
    return SweepSpec.from_toml(path)


def run_id(params: dict[str, Any], context: dict[str, Any] | None = None) -> str:
    """A stable 12-hex-digit id of a run: SHA-256 of the canonical JSON of its inputs."""
    text = json.dumps({"params": params, "context": context or {}}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:12]


def _short(params: dict[str, Any]) -> str:
    return "(" + ", ".join(f"{k}={v}" for k, v in params.items()) + ")"


def _read_toml(p: Path) -> dict[str, Any]:
    if p.is_dir():
        raise SpecError(f"spec file {str(p)!r} is a folder; give a .toml file")
    if not p.is_file():
        raise SpecError(f"spec file {str(p)!r} does not exist")
    try:
        return tomllib.loads(p.read_text())
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise SpecError(f"spec file {str(p)!r} is not valid TOML: {exc}") from None
    except RecursionError:
        raise SpecError(f"spec file {str(p)!r} nests arrays or tables too deeply") from None


def _only_keys(data: Any, allowed: set[str], where: str) -> None:
    if not isinstance(data, dict):
        raise SpecError(f"{where} must be a table")
    unknown = [k for k in data if k not in allowed]
    if unknown:
        raise SpecError(
            f"{where}: unknown key(s) {', '.join(map(repr, unknown))}; "
            f"valid: {', '.join(sorted(allowed))}"
        )


def _run_options(sw: dict[str, Any], where: str) -> tuple[str | None, str | None, float | None]:
    ctrl = sw.get("controller")
    if ctrl is not None and ctrl not in CONTROLLERS:
        raise SpecError(f"{where} controller = {ctrl!r}; choose one of {', '.join(CONTROLLERS)}")
    mode = sw.get("mode")
    if mode is not None and mode not in MODES:
        raise SpecError(f"{where} mode = {mode!r}; choose one of {', '.join(MODES)}")
    duration = sw.get("duration_s")
    if duration is not None:
        if (
            isinstance(duration, bool)
            or not isinstance(duration, int | float)
            or not (math.isfinite(duration) and duration > 0)
        ):
            raise SpecError(f"{where} duration_s must be a number > 0 s, got {duration!r}")
        duration = float(duration)
    return ctrl, mode, duration


def _load_base(base: Any, base_dir: str | Path, where: str) -> Scenario:
    if not isinstance(base, str):
        raise SpecError(f"{where} must be a scenario name or path, got {base!r}")
    p = Path(base_dir) / base
    try:
        return load_scenario(p if p.is_file() else base)
    except ScenarioError as exc:
        raise SpecError(f"{where}: {exc}") from None


def _parse_overrides(raw: Any, where: str) -> dict[str, Any]:
    if not isinstance(raw, dict):
        raise SpecError(f"{where} must be a table of scenario fields")
    out = _flatten_table(raw)
    for k, v in out.items():
        check_field(k, where)
        _check_value(v, f"{where} {k!r}")
    return out
