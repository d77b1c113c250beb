"""Tests of pegasus.control.hinf: Riccati equations (31)-(34), gamma_min, controller."""

from __future__ import annotations

import json
import math
import subprocess
import sys
import textwrap
from functools import cache
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import brentq

from pegasus.control.hinf import (
    HinfPlant,
    HinfSynthesis,
    hinf_norm,
    hinf_synthesis,
    paper_full_plant,
    pbh_report,
    reduced_design_model,
)
from pegasus.errors import HinfInfeasible, ParameterError, ShapeError

NU = (9.0, 16.0, 16.0)
MU = (7.0, 9.0, 9.0)
SIGMA1 = (10.0, 10.0, 5.0)
Q_D = np.array([0.0, math.radians(53.178), 0.0])

# Reference gamma_min of notes E32/N4 (prototype DGKF bisection).
GAMMA_MIN_REF = {1.0: 12.25329, 100.0: 249.0789}

# Riccati residuals are relative to ||A^T X|| + ||X A|| + ||X G X|| + ||Q||: a backward
# stable solver gives O(n * eps) ~ 1e-15; 1e-10 leaves five orders of slack for the
# ill-conditioning near gamma_min while still catching any wrong sign or transpose.
RICCATI_RTOL = 1e-10
# Z = Y (I - XY/g^2)^-1 is a non-linear function of two Riccati solutions each accurate
# to ~1e-13 relative; the inverse has condition <= 1/(1 - rho(XY)/g^2) ~ 1.3 here.
COUPLING_RTOL = 1e-8
# hinfsyn (SLICOT SB10AD) stops its own gamma iteration at a tolerance ~1e-5 relative.
HINFSYN_RTOL = 1e-4


def pegasus_mass_matrix(q: np.ndarray) -> np.ndarray:
    """Analytic M(q) of notes E9 (absolute joint angles) with the Table 1 values."""
    l1 = 0.297
    m1, m2 = 0.38, 0.34
    i1, i2, i3 = 0.000243, 0.000068, 0.000015
    lc1 = lc2 = 0.1485
    a2 = i2 + m1 * lc1**2 + m2 * l1**2
    a3 = i3 + m2 * lc2**2
    b = m2 * l1 * lc2
    c2, c3 = math.cos(q[1]), math.cos(q[2])
    m11 = i1 + a2 * c2**2 + a3 * c3**2 + 2 * b * c2 * c3
    m23 = b * math.cos(q[1] - q[2])
    return np.array([[m11, 0.0, 0.0], [0.0, a2, m23], [0.0, m23, a3]])


def minv_qd() -> np.ndarray:
    minv = np.linalg.inv(pegasus_mass_matrix(Q_D))
    return 0.5 * (minv + minv.T)


@cache
def design(rho: float, epsilon: float = 0.0) -> HinfSynthesis:
    return hinf_synthesis(reduced_design_model(NU, MU, minv_qd(), rho), epsilon=epsilon)


def rel_norm(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.linalg.norm(a - b)) / max(float(np.linalg.norm(b)), 1e-300)


def test_mass_matrix_helper_matches_notes() -> None:
    """M(q_d) from the E9 formulas reproduces the values quoted in notes E9."""
    m = pegasus_mass_matrix(Q_D)
    ref = np.array([[0.0395, 0, 0], [0, 0.0384, 0.0090], [0, 0.0090, 0.0075]])
    np.testing.assert_allclose(m, ref, atol=6e-5)


@pytest.mark.parametrize("rho", [1.0, 100.0])
def test_riccati_residuals_small(rho: float) -> None:
    """P solves (31) and Z solves the corrected (32) (B1 B1^T, C2^T C2; notes E33).

    The residuals are recomputed here from the printed formulas, independently of the
    module, and must be below RICCATI_RTOL relative to the size of the terms.
    """
    s = design(rho)
    pl, g, p, z = s.plant, s.gamma, np.array(s.P), np.array(s.Z)
    b1b1, b2b2 = pl.B1 @ pl.B1.T, pl.B2 @ pl.B2.T
    c1c1, c2c2 = pl.C1.T @ pl.C1, pl.C2.T @ pl.C2
    terms31 = [p @ pl.A, pl.A.T @ p, c1c1, p @ (b1b1 / g**2 - b2b2) @ p]
    res31 = sum(terms31)
    at = pl.A + b1b1 @ p / g**2
    terms32 = [at @ z, z @ at.T, b1b1, z @ (p @ b2b2 @ p / g**2 - c2c2) @ z]
    res32 = sum(terms32)
    assert np.linalg.norm(res31) <= RICCATI_RTOL * sum(np.linalg.norm(t) for t in terms31)
    assert np.linalg.norm(res32) <= RICCATI_RTOL * sum(np.linalg.norm(t) for t in terms32)
    assert s.residual_p < RICCATI_RTOL and s.residual_z < RICCATI_RTOL


@pytest.mark.parametrize("rho", [1.0, 10.0, 100.0])
def test_p_z_psd_and_a1_a2_stable(rho: float) -> None:
    """P >= 0, Z >= 0 (here even > 0), A1 and A2 Hurwitz, closed loop Hurwitz."""
    s = design(rho)
    assert s.min_eig_p > 0 and s.min_eig_z > 0
    assert np.linalg.eigvalsh(s.P).min() > 0 and np.linalg.eigvalsh(s.Z).min() > 0
    assert s.abscissa_a1 < 0 and s.abscissa_a2 < 0
    assert s.closed_loop_poles.real.max() < 0
    assert s.controller_poles.real.max() < 0
    assert s.spectral_radius_xy < s.gamma**2


@pytest.mark.parametrize("rho", [1.0, 100.0])
def test_z_equals_coupled_dgkf(rho: float) -> None:
    """E33: with eps = 0, P = X and Z = Y (I - XY/g^2)^-1 (coupled form of DGKF)."""
    s = design(rho)
    x, y, g = np.array(s.X), np.array(s.Y), s.gamma
    assert rel_norm(np.array(s.P), x) < COUPLING_RTOL
    z_dgkf = y @ np.linalg.inv(np.eye(x.shape[0]) - x @ y / g**2)
    assert rel_norm(np.array(s.Z), z_dgkf) < COUPLING_RTOL


def test_gamma_min_matches_notes_reference() -> None:
    """gamma_min at rho = 1 and 100 matches notes N4 (12.25329, 249.0789) to 1e-4."""
    for rho, ref in GAMMA_MIN_REF.items():
        assert design(rho).gamma_min == pytest.approx(ref, rel=HINFSYN_RTOL)


_HINFSYN_SCRIPT = textwrap.dedent(
    """
    import sys, json, numpy as np, control
    d = np.load(sys.argv[1])
    P = control.ss(d["A"], d["B"], d["C"], d["D"])
    K, CL, gam, rcond = control.hinfsyn(P, int(d["nmeas"]), int(d["ncon"]))
    np.savez(sys.argv[2], A=CL.A, B=CL.B, C=CL.C, D=CL.D)
    print(json.dumps({"gamma": float(gam), "rcond": [float(r) for r in rcond]}))
    """
)


def hinfsyn_design(plant: HinfPlant, tmp_path: Path) -> tuple[float, list[float], tuple]:
    """control.hinfsyn (SLICOT SB10AD) in a subprocess with a 240 s timeout (#152).

    Returns its reported gamma, its four reciprocal condition estimates and its closed loop
    (A, B, C, D).
    """
    pytest.importorskip("control")
    pytest.importorskip("slycot")
    ss = plant.to_statespace()
    f, f_cl = tmp_path / "plant.npz", tmp_path / "closed_loop.npz"
    np.savez(f, A=ss.A, B=ss.B, C=ss.C, D=ss.D, nmeas=plant.n_y, ncon=plant.n_u)
    try:
        out = subprocess.run(
            [sys.executable, "-c", _HINFSYN_SCRIPT, str(f), str(f_cl)],
            capture_output=True,
            text=True,
            timeout=240,
            check=True,
        )
    except subprocess.TimeoutExpired:
        pytest.fail("control.hinfsyn did not return within 240 s (python-control #152)")
    rep = json.loads(out.stdout.strip().splitlines()[-1])
    cl = np.load(f_cl)
    return rep["gamma"], rep["rcond"], (cl["A"], cl["B"], cl["C"], cl["D"])


# SLICOT's reported gamma is trusted only when its Riccati solutions are well conditioned:
# at rho = 1 SB10AD reports gamma = 1.55 with rcond(X) ~ 1e-16 while its own controller
# gives a closed-loop norm of 12.28 (docs/hinf-design.md); the achieved norm is what counts.
HINFSYN_RCOND_MIN = 1e-10
# SB10AD stops its gamma iteration early; its controller is within 0.3 % of our optimum
# here (rho = 1: 12.284 vs 12.253; rho = 100: 249.082 vs 249.080): 1 % bounds it.
HINFSYN_SUBOPTIMAL_RTOL = 1e-2


@pytest.mark.parametrize("rho", [1.0, 100.0])
def test_gamma_min_matches_hinfsyn(rho: float, tmp_path: Path) -> None:
    """Cross-check of our DGKF bisection against SLICOT's synthesis (an independent code).

    No stabilising controller beats gamma_min: hinfsyn's closed loop is stable with
    ||T_zw||_inf >= gamma_min (1 - 1e-4), and near-optimal, within 1 % of gamma_min.
    Where SLICOT's Riccati solutions are well conditioned, its reported gamma equals
    gamma_min to HINFSYN_RTOL.
    """
    s = design(rho)
    gam, rcond, (a, b, c, d) = hinfsyn_design(s.plant, tmp_path)
    assert np.linalg.eigvals(a).real.max() < 0
    norm = hinf_norm(a, b, c, d)
    assert s.gamma_min * (1 - HINFSYN_RTOL) <= norm <= s.gamma_min * (1 + HINFSYN_SUBOPTIMAL_RTOL)
    if min(rcond) > HINFSYN_RCOND_MIN:
        assert s.gamma_min == pytest.approx(gam, rel=HINFSYN_RTOL)
    if rho == 100.0:  # well conditioned here: the strict comparison must have run
        assert min(rcond) > HINFSYN_RCOND_MIN


@pytest.mark.parametrize("rho", [1.0, 100.0])
def test_closed_loop_norm_between_gamma_min_and_gamma(rho: float) -> None:
    """gamma_min (1 - 1e-3) <= ||T_zw||_inf < gamma for the central controller.

    1e-3 covers the 1e-6 bisection tolerance and the norm's own 1e-6 accuracy with
    ample margin; no stabilising controller can do better than gamma_min.
    """
    s = design(rho)
    norm = s.closed_loop_hinf_norm()
    assert s.gamma_min * (1 - 1e-3) <= norm < s.gamma


@pytest.mark.parametrize("rho", [1.0, 100.0])
def test_hinf_norm_agrees_with_sweep_and_python_control(rho: float) -> None:
    """Own Hamiltonian norm >= a dense frequency sweep and = control.norm to 1e-5."""
    ct = pytest.importorskip("control")
    a, b, c, d = design(rho).closed_loop()
    norm = hinf_norm(a, b, c, d)
    w = np.geomspace(1e-3, 1e3, 3000)
    sweep = max(
        np.linalg.svd(c @ np.linalg.solve(1j * wk * np.eye(a.shape[0]) - a, b))[1][0] for wk in w
    )
    assert sweep <= norm * (1 + 1e-6)
    assert norm == pytest.approx(sweep, rel=1e-2)
    ref = float(ct.norm(ct.ss(a, b, c, d), p="inf", tol=1e-9))
    assert norm == pytest.approx(ref, rel=1e-5)


def test_hinf_norm_analytic_second_order() -> None:
    """||1/(s^2 + 2 z s + 1)||_inf = 1/(2 z sqrt(1 - z^2)) for z < 1/sqrt2 (to 1e-6)."""
    for zeta in (0.5, 0.1, 0.01):
        a = np.array([[0.0, 1.0], [-1.0, -2 * zeta]])
        b = np.array([[0.0], [1.0]])
        c = np.array([[1.0, 0.0]])
        exact = 1 / (2 * zeta * math.sqrt(1 - zeta**2))
        assert hinf_norm(a, b, c) == pytest.approx(exact, rel=2e-6)
    assert hinf_norm([[-1.0]], [[1.0]], [[1.0]], [[0.5]]) == pytest.approx(1.5, rel=2e-6)
    assert math.isinf(hinf_norm([[1.0]], [[1.0]], [[1.0]]))


def test_gamma_below_gamma_min_raises() -> None:
    """A gamma below gamma_min raises HinfInfeasible carrying gamma_min."""
    s = design(1.0)
    with pytest.raises(HinfInfeasible, match="gamma_min") as info:
        hinf_synthesis(s.plant, gamma=0.99 * s.gamma_min)
    assert info.value.gamma_min == pytest.approx(s.gamma_min, rel=1e-9)
    # Just above gamma_min it is feasible.
    ok = hinf_synthesis(s.plant, gamma=1.01 * s.gamma_min)
    assert ok.gamma == pytest.approx(1.01 * s.gamma_min)


def test_paper_12_state_plant_is_infeasible() -> None:
    """E31: the 12-state plant is not stabilisable/detectable; the error says why."""
    plant = paper_full_plant(NU, MU, SIGMA1, minv_qd(), 1.0)
    assert plant.n_states == 12 and plant.n_w == 9 and plant.n_z == 6 and plant.n_y == 3
    rep = pbh_report(plant)
    assert [m.rank for m in rep.uncontrollable] == [9]
    assert [m.rank for m in rep.undetectable] == [6]
    assert abs(rep.uncontrollable[0].eigenvalue) < 1e-9
    # The uncontrollable left directions are exactly span{e_x4i - sigma1_i e_x2i}.
    dirs = rep.uncontrollable[0].directions
    for i, s1 in enumerate(SIGMA1):
        v = np.zeros(12)
        v[9 + i], v[3 + i] = 1.0, -s1
        assert np.allclose(v @ plant.A, 0) and np.allclose(v @ plant.B2, 0)
        coef = np.linalg.lstsq(dirs, v, rcond=None)[0]
        assert np.linalg.norm(dirs @ coef - v) < 1e-9
    assert set(rep.undetectable[0].states) == {f"x{k}[{i}]" for k in (1, 4) for i in range(3)}
    with pytest.raises(HinfInfeasible) as info:
        hinf_synthesis(plant)
    msg = str(info.value)
    for word in (
        "uncontrollable",
        "unobservable",
        "x4[2]",
        "x1[0]",
        "reduced_design_model",
    ):
        assert word in msg
    assert info.value.gamma_min is None


@pytest.mark.parametrize("epsilon", [1e-4, 1e-2])
def test_epsilon_perturbed_solutions_positive_definite(epsilon: float) -> None:
    """Eqs (33)-(34) with eps > 0 have positive definite stabilising solutions."""
    s = design(100.0, epsilon)
    assert s.epsilon == epsilon
    assert s.min_eig_p > 0 and s.min_eig_z > 0
    assert s.abscissa_a1 < 0 and s.abscissa_a2 < 0
    pl, g, p = s.plant, s.gamma, np.array(s.P)
    res33 = (
        p @ pl.A
        + pl.A.T @ p
        + pl.C1.T @ pl.C1
        + p @ (pl.B1 @ pl.B1.T / g**2 - pl.B2 @ pl.B2.T) @ p
        + epsilon * np.eye(pl.n_states)
    )
    assert np.linalg.norm(res33) < RICCATI_RTOL * np.linalg.norm(pl.C1.T @ pl.C1) * 10
    assert s.closed_loop_hinf_norm() < s.gamma
    assert s.residual_z < RICCATI_RTOL


def scalar_plant(a: float, c: float) -> HinfPlant:
    """x' = a x + w1 + u, z = [c x; u], y = x + w2 (normalised, 1 state)."""
    return HinfPlant(
        A=np.array([[a]]),
        B1=np.array([[1.0, 0.0]]),
        B2=np.array([[1.0]]),
        C1=np.array([[c], [0.0]]),
        D12=np.array([[0.0], [1.0]]),
        C2=np.array([[1.0]]),
        D21=np.array([[0.0, 1.0]]),
    )


@pytest.mark.parametrize("c", [2.0, 0.5])
def test_scalar_integrator_gamma_min_closed_form(c: float) -> None:
    """a = 0: X = c/sqrt(1 - g^-2), Y = 1/sqrt(1 - c^2 g^-2), XY < g^2 iff g^2 > 1+c^2.

    So gamma_min = sqrt(1 + c^2) exactly (coupling-limited); bisection to 1e-6 rel.
    """
    s = hinf_synthesis(scalar_plant(0.0, c))
    assert s.gamma_min == pytest.approx(math.sqrt(1 + c**2), rel=2e-6)
    g = s.gamma
    assert s.X[0, 0] == pytest.approx(c / math.sqrt(1 - 1 / g**2), rel=1e-10)
    assert s.Y[0, 0] == pytest.approx(1 / math.sqrt(1 - c**2 / g**2), rel=1e-10)


def test_scalar_unstable_gamma_min_scalar_root() -> None:
    """a = 1, c = 2: gamma_min is the root of X(g) Y(g) = g^2 of the scalar AREs.

    X = (a + sqrt(a^2 + c^2 (1 - g^-2)))/(1 - g^-2), Y = (a + sqrt(a^2 + 1 - c^2
    g^-2))/(1 - c^2 g^-2), valid for g > max(1, c); brentq on the closed forms.
    """
    a, c = 1.0, 2.0

    def f(g: float) -> float:
        kx, ky = 1 - 1 / g**2, 1 - c**2 / g**2
        x = (a + math.sqrt(a**2 + c**2 * kx)) / kx
        y = (a + math.sqrt(a**2 + ky)) / ky
        return x * y - g**2

    ref = brentq(f, c * (1 + 1e-9), 1e3, xtol=1e-14)
    s = hinf_synthesis(scalar_plant(a, c))
    assert s.gamma_min == pytest.approx(ref, rel=2e-6)


def test_gamma_none_uses_factor_and_as_dict_is_json() -> None:
    """gamma=None gives gamma_factor * gamma_min; as_dict() is JSON serialisable."""
    s = hinf_synthesis(design(1.0).plant, gamma_factor=1.5)
    assert s.gamma == pytest.approx(1.5 * s.gamma_min)
    d = json.loads(json.dumps(s.as_dict()))
    assert d["rho"] == 1.0 and len(d["closed_loop_poles"]) == 12
    assert all(len(p) == 2 for p in d["controller_poles"])


def test_result_arrays_are_read_only() -> None:
    """Result and plant matrices are frozen (writeable=False)."""
    s = design(1.0)
    for arr in (s.P, s.Z, s.X, s.Y, s.Ak, s.Bk, s.Ck, s.plant.A, s.plant.B1):
        assert not arr.flags.writeable
    with pytest.raises(ValueError):
        s.P[0, 0] = 1.0


def test_reduced_model_structure_and_statespace() -> None:
    """E32 matrices and the [w; u] -> [z; y] StateSpace have the documented shapes."""
    pl = reduced_design_model(NU, MU, minv_qd(), 3.0)
    assert (pl.n_states, pl.n_w, pl.n_u, pl.n_z, pl.n_y) == (6, 6, 3, 6, 3)
    np.testing.assert_allclose(pl.A[3:, :3], -np.diag(NU))
    np.testing.assert_allclose(pl.B1[3:, 3:], minv_qd())
    np.testing.assert_allclose(pl.C1[3:, :3], 3.0 * np.eye(3))
    pytest.importorskip("control")
    ss = pl.to_statespace()
    assert ss.B.shape == (6, 9) and ss.C.shape == (9, 6) and ss.D.shape == (9, 9)


def test_invalid_parameters_raise_typed_errors() -> None:
    """Bad gains, rho, mass matrix and plant shapes raise ParameterError/ShapeError."""
    minv = minv_qd()
    with pytest.raises(ParameterError, match="nu"):
        reduced_design_model((0.0, 1.0, 1.0), MU, minv, 1.0)
    with pytest.raises(ParameterError, match="mu"):
        reduced_design_model(NU, (1.0, 1.0), minv, 1.0)
    with pytest.raises(ParameterError, match="rho"):
        reduced_design_model(NU, MU, minv, -1.0)
    with pytest.raises(ParameterError, match="symmetric"):
        reduced_design_model(NU, MU, minv + np.triu(np.ones((3, 3)), 1), 1.0)
    with pytest.raises(ParameterError, match="positive definite"):
        reduced_design_model(NU, MU, -minv, 1.0)
    with pytest.raises(ParameterError, match="shape"):
        reduced_design_model(NU, MU, np.eye(2), 1.0)
    with pytest.raises(ShapeError, match="expected"):
        HinfPlant(
            np.eye(2),
            np.ones((3, 1)),
            np.ones((2, 1)),
            np.ones((1, 2)),
            np.ones((1, 1)),
            np.ones((1, 2)),
            np.ones((1, 1)),
        )
    pl = design(1.0).plant
    for kw in (
        {"gamma_factor": 1.0},
        {"epsilon": -1.0},
        {"rtol": 0.5},
        {"gamma": -2.0},
    ):
        with pytest.raises(ParameterError):
            hinf_synthesis(pl, **kw)


def test_non_normalised_plant_rejected() -> None:
    """D12^T D12 != I is outside the formulas (31)-(36); HinfInfeasible says so."""
    p = scalar_plant(0.0, 2.0)
    bad = HinfPlant(p.A, p.B1, p.B2, p.C1, 2 * p.D12, p.C2, p.D21)
    with pytest.raises(HinfInfeasible, match="D12\\^T D12 = I"):
        hinf_synthesis(bad)


def test_gamma_min_is_remembered_per_plant_value(monkeypatch):
    """A second synthesis of an equal plant (a new object) repeats no bisection and gives
    the identical result; a different plant is bisected afresh."""
    from pegasus.control import hinf as H
    from pegasus.control.hinf import riccati

    minv = np.diag([50.0, 80.0, 120.0])
    first = H.hinf_synthesis(H.reduced_design_model([9.0, 16.0, 16.0], [7.0, 9.0, 9.0], minv,
                                                    100.0))
    calls = []
    real = riccati._feasible
    monkeypatch.setattr(riccati, "_feasible", lambda p, g: calls.append(g) or real(p, g))
    again = H.hinf_synthesis(H.reduced_design_model([9.0, 16.0, 16.0], [7.0, 9.0, 9.0],
                                                    minv.copy(), 100.0))
    assert calls == [] and again.gamma_min == first.gamma_min and again.gamma == first.gamma
    np.testing.assert_array_equal(again.controller_poles, first.controller_poles)
    H.hinf_synthesis(H.reduced_design_model([9.0, 16.0, 16.0], [7.0, 9.0, 9.0], 1.01 * minv,
                                            100.0))
    assert len(calls) > 10
