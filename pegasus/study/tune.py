"""Tuning the sliding-mode gains (lambda, mu, nu, beta) for fewer rebounds.

A tuning spec is a TOML file::

    [tune]
    base = "paper"          # bundled scenario name or scenario file (relative to the spec)
    controller = "smc-hinf" # optional overrides, as in a sweep
    mode = "output"
    duration_s = 2.0
    shared = true           # one value per gain for every joint (false: one per joint)
    budget = 40             # most simulations the optimiser may run (the baseline excluded)
    seed = 0
    beta_margin = 1.1       # beta_i >= beta_margin * N_i (N_i = |w1_i| amplitude)

    [overrides]             # the operating condition, applied to the baseline too
    "wall.stiffness_N_m" = 3e4

    [bounds]                # [low, high] per gain (defaults below)
    lambda = [5.0, 80.0]
    mu = [1.0, 20.0]
    nu = [1.0, 60.0]
    beta = [0.1, 5.0]

Objective (minimised): ``J = 1000 rebounds + overshoot + settling`` with overshoot =
max(0, peak force - F_d) / F_d and settling = settling time / duration (if the force never
settles into the band: 2 + min(1, |final force error| / F_d)). The weight 1000 makes it
lexicographic in practice: one rebound costs more than any realistic overshoot, so rebounds
come first, then peak force and settling time equally weighted. A run that diverges or fails
scores 1e6.

Constraints (all enforced by construction, then re-checked on the result):

* a valid Lyapunov function of the sliding dynamics exists: mu_i, nu_i > 0 (bounds must be
  positive), so s^2 + mu_i s + nu_i is Hurwitz and `SlidingModeGains.lyapunov_matrix` is
  positive definite. The paper's Lemma-1 condition 6 - 2 mu - 4 nu = 0 is not imposed
  (docs/paper-notes.md E22: it fails for Table 2 and is not needed for the valid V);
* the reaching condition of Theorem 1 in the torque reading (E19): beta_i > N_i, enforced as
  beta_i >= beta_margin N_i through the lower bound of beta;
* gamma feasible: the H-infinity synthesis of the scenario (at its gamma or gamma_factor)
  must succeed for the candidate (nu, mu); a candidate that raises `HinfInfeasible` scores
  1e6 and is never returned.

Optimiser: `scipy.optimize.differential_evolution` (seeded, polish off, deferred updating)
with a population of ``min(budget, max(5, 2 d))`` members (d variables) started from a
seeded Latin hypercube whose first member is the base scenario's gains clipped to the
bounds, and as many generations as the budget allows. Each generation is evaluated on the
executor (local processes, or dask), so runs are parallel.
"""

from __future__ import annotations

import concurrent.futures as cf
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from pegasus.errors import HinfInfeasible, PegasusError, SimulationDiverged
from pegasus.scenario import Scenario
from pegasus.study.sweep import SpecError, evaluate, make_executor
from pegasus.study.sweep.executors import _map
from pegasus.study.sweep.spec import (
    _load_base,
    _only_keys,
    _parse_overrides,
    _read_toml,
    _run_options,
)

GAINS = ("lambda", "mu", "nu", "beta")
DEFAULT_BOUNDS = {"lambda": (5.0, 80.0), "mu": (1.0, 20.0), "nu": (1.0, 60.0), "beta": (0.1, 5.0)}
REBOUND_WEIGHT = 1000.0
BASELINES = ("computed-torque", "pd")
"""The controllers `tune` reports next to the tuned paper law, under the same condition."""
FAILURE_SCORE = 1e6


@dataclass(frozen=True)
class TuneSpec:
    """A validated tuning problem."""

    base: Scenario
    controller: str | None = None
    mode: str | None = None
    duration_s: float | None = None
    shared: bool = True
    budget: int = 40
    seed: int = 0
    beta_margin: float = 1.1
    overrides: dict[str, Any] = field(default_factory=dict)
    bounds: dict[str, tuple[float, float]] = field(default_factory=lambda: dict(DEFAULT_BOUNDS))
    source: str = "spec"

    @classmethod
    def from_toml(cls, path: str | Path) -> TuneSpec:
        """Read and validate a tuning spec file."""
        p = Path(path)
        return cls.from_dict(_read_toml(p), base_dir=p.parent, source=str(p))

    @classmethod
    def from_dict(
        cls, data: dict[str, Any], *, base_dir: str | Path = ".", source: str = "spec"
    ) -> TuneSpec:
        """Validate a nested dict as read from TOML."""
        _only_keys(data, {"tune", "overrides", "bounds"}, source)
        tu = data.get("tune", {})
        where = f"{source}: [tune]"
        _only_keys(
            tu,
            {
                "base",
                "controller",
                "mode",
                "duration_s",
                "shared",
                "budget",
                "seed",
                "beta_margin",
            },
            where,
        )
        ctrl, mode, duration = _run_options(tu, where)
        if ctrl is not None and ctrl not in ("smc-hinf", "smc"):
            raise SpecError(f"{where} controller must be smc-hinf or smc to tune its gains")
        shared = tu.get("shared", True)
        if not isinstance(shared, bool):
            raise SpecError(f"{where} shared must be true or false")
        budget = tu.get("budget", 40)
        if isinstance(budget, bool) or not isinstance(budget, int) or budget < 5:
            raise SpecError(f"{where} budget must be an integer >= 5 simulations, got {budget!r}")
        seed = tu.get("seed", 0)
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            raise SpecError(f"{where} seed must be an integer >= 0, got {seed!r}")
        margin = tu.get("beta_margin", 1.1)
        if isinstance(margin, bool) or not isinstance(margin, int | float) or not margin > 1.0:
            raise SpecError(f"{where} beta_margin must be a number > 1 (beta_i > N_i)")
        base = _load_base(tu.get("base", "paper"), base_dir, f"{where} base")
        overrides = _parse_overrides(data.get("overrides", {}), f"{source}: [overrides]")
        bounds = dict(DEFAULT_BOUNDS)
        raw_b = data.get("bounds", {})
        _only_keys(raw_b, set(GAINS), f"{source}: [bounds]")
        for k, v in raw_b.items():
            if (
                not isinstance(v, list)
                or len(v) != 2
                or not all(isinstance(x, int | float) and not isinstance(x, bool) for x in v)
                or not all(math.isfinite(x) for x in v)
            ):
                raise SpecError(f"{source}: [bounds] {k} must be [low, high], got {v!r}")
            lo, hi = float(v[0]), float(v[1])
            if not lo < hi:
                raise SpecError(f"{source}: [bounds] {k}: empty range, low {lo} >= high {hi}")
            if lo <= 0 and k != "beta":
                raise SpecError(
                    f"{source}: [bounds] {k} low must be > 0 (mu, nu > 0: Hurwitz sliding "
                    f"dynamics; lambda > 0: reaching), got {lo}"
                )
            if lo < 0:
                raise SpecError(f"{source}: [bounds] beta low must be >= 0, got {lo}")
            bounds[k] = (lo, hi)
        spec = cls(
            base,
            ctrl,
            mode,
            duration,
            shared,
            budget,
            seed,
            float(margin),
            overrides,
            bounds,
            source,
        )
        spec.variable_bounds()  # beta bound vs N_i
        return spec

    @property
    def scenario(self) -> Scenario:
        """The base scenario with the overrides applied (the operating condition)."""
        return self.base.replace(**self.overrides) if self.overrides else self.base

    @property
    def n_joints(self) -> int:
        """Joints of the robot (from the initial posture)."""
        return len(self.scenario.initial.q_deg)

    def disturbance_bound(self) -> np.ndarray:
        """N_i = |w1_i| amplitude [N m] per joint (the sinusoids' sup)."""
        amp = np.abs(np.asarray(self.scenario.disturbances.w1_amplitude_N_m, dtype=float))
        n = self.n_joints
        return np.full(n, amp[0]) if amp.size == 1 else amp

    def variable_bounds(self) -> list[tuple[float, float]]:
        """Bounds of the optimisation vector (gain-major: lambda.., mu.., nu.., beta..)."""
        n = 1 if self.shared else self.n_joints
        N = self.disturbance_bound()
        out: list[tuple[float, float]] = []
        for g in GAINS:
            lo, hi = self.bounds[g]
            for j in range(n):
                if g == "beta":
                    need = self.beta_margin * float(N.max() if self.shared else N[j])
                    lo = max(self.bounds["beta"][0], need)
                    if not lo < hi:
                        raise SpecError(
                            f"{self.source}: [bounds] beta high {hi} must exceed "
                            f"beta_margin * N = {need:g} N m (reaching condition beta_i > N_i)"
                        )
                out.append((lo, hi))
        return out

    def gains_of(self, x: np.ndarray) -> dict[str, list[float]]:
        """The per-joint gains of an optimisation vector."""
        n = self.n_joints
        k = 1 if self.shared else n
        out = {}
        for i, g in enumerate(GAINS):
            vals = [float(v) for v in x[i * k : (i + 1) * k]]
            out[g] = vals * n if self.shared else vals
        return out

    def scenario_for(self, gains: dict[str, list[float]]) -> Scenario:
        """The operating condition with these gains."""
        return self.scenario.replace(**{f"controller.{g}": gains[g] for g in GAINS})

    def base_gains(self) -> dict[str, list[float]]:
        """The base scenario's gains (Table 2 for "paper"), per joint."""
        c = self.scenario.controller
        n = self.n_joints

        def pj(v: tuple[float, ...]) -> list[float]:
            return list(v) * n if len(v) == 1 else list(v)

        return {"lambda": pj(c.lambda_), "mu": pj(c.mu), "nu": pj(c.nu), "beta": pj(c.beta)}


def load_tune_spec(path: str | Path) -> TuneSpec:
    """`TuneSpec.from_toml`."""
    return TuneSpec.from_toml(path)


def objective(metrics: dict[str, Any] | None, duration: float) -> float:
    """J of the module docstring (FAILURE_SCORE for a failed run)."""
    if metrics is None:
        return FAILURE_SCORE
    fd = float(metrics["force_ref_N"]) or 1.0
    over = max(0.0, float(metrics["peak_force_N"]) - fd) / fd
    st = metrics.get("settling_time_s")
    if st is None:  # never settled: 2, plus the final force error to rank such runs
        settle = 2.0 + min(1.0, abs(float(metrics["force_error_N"])) / fd)
    else:
        settle = float(st) / duration
    return REBOUND_WEIGHT * int(metrics["rebounds"]) + over + settle


SUMMARY_KEYS = (
    "rebounds",
    "contacts",
    "peak_force_N",
    "force_overshoot_pct",
    "settling_time_s",
    "permanent_contact_time_s",
    "impact_velocity_m_s",
    "ss_force_error_N",
    "gamma",
)


def evaluate_gains(task: dict[str, Any]) -> dict[str, Any]:
    """Worker entry point: simulate one candidate; returns J, metrics summary, status."""
    scenario = Scenario.from_toml_text(task["toml"]).replace(
        **{f"controller.{g}": task["gains"][g] for g in GAINS}
    )
    duration = task["duration"] or scenario.simulation.duration_s
    out: dict[str, Any] = {"gains": task["gains"], "status": "ok", "error": ""}
    try:
        m = evaluate(
            scenario, controller=task["controller"], mode=task["mode"], duration=task["duration"]
        )
    except SimulationDiverged as exc:
        out.update(status="diverged", error=str(exc).split("\n")[0], J=FAILURE_SCORE, metrics={})
        return out
    except HinfInfeasible as exc:
        out.update(
            status="hinf-infeasible", error=str(exc).split("\n")[0], J=FAILURE_SCORE, metrics={}
        )
        return out
    except PegasusError as exc:
        out.update(status="error", error=str(exc).split("\n")[0], J=FAILURE_SCORE, metrics={})
        return out
    out["metrics"] = {k: m.get(k) for k in SUMMARY_KEYS}
    out["J"] = objective(m, duration)
    return out


@dataclass
class TuneResult:
    """The tuned gains, the baseline under the same condition, and the search record."""

    gains: dict[str, list[float]]
    objective: float
    metrics: dict[str, Any]
    baseline_gains: dict[str, list[float]]
    baseline_objective: float
    baseline_metrics: dict[str, Any]
    constraints: dict[str, Any]
    evaluations: int
    history: list[dict[str, Any]]
    condition: dict[str, Any]
    best_baseline: dict[str, Any] = field(default_factory=dict)
    """The better of the baseline controllers (`BASELINES`) under the same condition:
    ``controller``, ``objective``, ``metrics``, ``status`` and ``all`` (J of each)."""

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready."""
        return {
            "condition": self.condition,
            "tuned": {"gains": self.gains, "objective": self.objective, "metrics": self.metrics},
            "baseline": {
                "gains": self.baseline_gains,
                "objective": self.baseline_objective,
                "metrics": self.baseline_metrics,
            },
            "best_baseline": self.best_baseline,
            "constraints": self.constraints,
            "evaluations": self.evaluations,
            "history": self.history,
        }


def check_constraints(spec: TuneSpec, gains: dict[str, list[float]]) -> dict[str, Any]:
    """The stability conditions of the module docstring, evaluated for ``gains``."""
    from pegasus.control.sliding_mode import SlidingModeGains
    from pegasus.scenario import build

    g = SlidingModeGains(*(tuple(gains[k]) for k in GAINS))
    poles = g.sliding_poles()
    N = spec.disturbance_bound()
    out: dict[str, Any] = {
        "mu_nu_positive": bool(np.all(np.asarray(g.mu) > 0) and np.all(np.asarray(g.nu) > 0)),
        "sliding_poles_hurwitz": bool(np.all(poles.real < 0)),
        "lyapunov_min_eig": float(np.linalg.eigvalsh(g.lyapunov_matrix()).min()),
        "reaching_beta_gt_N": bool(np.all(np.asarray(g.beta) > N)),
        "N_N_m": N.tolist(),
        "paper_lemma1_condition": g.paper_lemma1_condition().tolist(),
    }
    kind = spec.controller or spec.scenario.controller.kind
    if kind == "smc-hinf":
        try:
            setup = build(spec.scenario_for(gains), controller=kind, mode=spec.mode)
            out["gamma_feasible"] = True
            out["gamma"] = float(setup.synthesis.gamma)
        except HinfInfeasible as exc:
            out["gamma_feasible"] = False
            out["gamma_error"] = str(exc)
    out["ok"] = bool(
        out["mu_nu_positive"]
        and out["sliding_poles_hurwitz"]
        and out["lyapunov_min_eig"] > 0
        and out["reaching_beta_gt_N"]
        and out.get("gamma_feasible", True)
    )
    return out


def tune(
    spec: TuneSpec,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    executor: cf.Executor | None = None,
    oversubscribe: bool = False,
) -> TuneResult:
    """Search the gains of ``spec`` (see the module docstring) and compare with the base's.

    ``oversubscribe`` allows more than `WORKERS_PER_CORE` local workers per core (as for
    `pegasus.study.sweep.run_sweep`).
    """
    from scipy.optimize import differential_evolution
    from scipy.stats import qmc

    bounds = spec.variable_bounds()
    d = len(bounds)
    npop = min(spec.budget, max(5, 2 * d))
    generations = spec.budget // npop - 1  # the initial population is one generation
    lo = np.array([b[0] for b in bounds])
    hi = np.array([b[1] for b in bounds])
    init = qmc.scale(qmc.LatinHypercube(d=d, seed=spec.seed).random(npop), lo, hi)
    bg = spec.base_gains()
    n = spec.n_joints
    x0 = np.array(
        [
            float(np.median(bg[g])) if spec.shared else bg[g][j]
            for g in GAINS
            for j in range(1 if spec.shared else n)
        ]
    )
    init[0] = np.clip(x0, lo, hi)
    toml = spec.scenario.to_toml()
    history: list[dict[str, Any]] = []
    cache: dict[bytes, dict[str, Any]] = {}

    def task(gains: dict[str, list[float]]) -> dict[str, Any]:
        return {
            "toml": toml,
            "gains": gains,
            "controller": spec.controller,
            "mode": spec.mode,
            "duration": spec.duration_s,
        }

    handle = (None if executor is not None
              else make_executor(workers, scheduler, oversubscribe))
    ex = executor if executor is not None else handle.executor  # type: ignore[union-attr]

    def batch_map(_func: Any, population: Any) -> list[float]:
        xs = [np.asarray(x, dtype=float) for x in population]
        todo = [x for x in xs if x.tobytes() not in cache]
        if len(history) + len(todo) > spec.budget:
            todo = todo[: max(0, spec.budget - len(history))]
        results = list(_map(ex, evaluate_gains, [task(spec.gains_of(x)) for x in todo]))
        for x, r in zip(todo, results, strict=True):
            r = dict(r, x=x.tolist(), evaluation=len(history))
            cache[x.tobytes()] = r
            history.append(r)
        return [cache[x.tobytes()]["J"] if x.tobytes() in cache else FAILURE_SCORE for x in xs]

    try:
        if generations >= 1:
            differential_evolution(
                _unused,
                bounds,
                seed=spec.seed,
                init=init,
                maxiter=generations,
                polish=False,
                updating="deferred",
                workers=batch_map,
                tol=0.0,
                atol=0.0,
            )
        else:
            batch_map(None, init)
        ok = [h for h in history if h["status"] == "ok"]
        best = min(ok or history, key=lambda h: (h["J"], h["evaluation"]))
        base = evaluate_gains(task(bg))
        others = list(_map(ex, evaluate_gains,
                           [dict(task(bg), controller=kind) for kind in BASELINES]))
    finally:
        if handle is not None:
            handle.close()
    duration = spec.duration_s or spec.scenario.simulation.duration_s
    kind, top = min(zip(BASELINES, others, strict=True), key=lambda kr: kr[1]["J"])
    best_baseline = {
        "controller": kind,
        "objective": float(top["J"]),
        "metrics": top["metrics"],
        "status": top["status"],
        "all": {k: float(r["J"]) for k, r in zip(BASELINES, others, strict=True)},
    }
    return TuneResult(
        gains=best["gains"],
        objective=float(best["J"]),
        metrics=best["metrics"],
        baseline_gains=bg,
        baseline_objective=float(base["J"]),
        baseline_metrics=base["metrics"] | {"status": base["status"]},
        constraints=check_constraints(spec, best["gains"]),
        evaluations=len(history),
        history=[
            {k: h[k] for k in ("evaluation", "gains", "J", "status", "error", "metrics")}
            for h in history
        ],
        condition={
            "base": spec.base.name,
            "overrides": spec.overrides,
            "controller": spec.controller or spec.scenario.controller.kind,
            "mode": spec.mode or spec.scenario.controller.mode,
            "duration_s": duration,
            "shared": spec.shared,
            "budget": spec.budget,
            "seed": spec.seed,
        },
        best_baseline=best_baseline,
    )


def _unused(x: np.ndarray) -> float:  # pragma: no cover - evaluation goes through batch_map
    raise AssertionError("differential_evolution evaluates through the workers map")
