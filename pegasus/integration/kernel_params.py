"""Packing of a plant into the arrays the compiled kernels read (`pegasus.integration.kernels`).

``P = (ji, jA, mi, fp, mf, anc, inert, Tm, frc, w1, w2, jR, jP, *workspace)`` for a chain
of n joints:

* ji (n, 2) int: parent joint index (-1 for the base) and kind (0 revolute, 1 prismatic);
* jA (n, 3): joint axes; jR (n, 3, 3), jP (n, 3): joint placements in the parent [m];
* inert (n, 6, 6): spatial inertias of the bodies (Pinocchio's [f; n] convention);
* mi (7,) int: tip joint, has wall, generated chain dynamics, has friction, has w1, has w2,
  identity coordinates;
* fp (3,): tip frame origin in its joint [m]; anc (n,) bool: joints supporting the tip;
* mf (11,): gravity [m/s^2], wall normal, wall point [m], stiffness k [N/m], damping c [N s/m];
* Tm (3, n, n): T, T^-1, T^-T of the coordinate map q_urdf = T q;
* frc (3, n): sigma0 [N m s/rad], sigma1 [N m/rad], sigma1 / Fc of the Dahl model (eqs 4-5);
* w1, w2 (4, n): amplitude, omega, phase, offset of `Sinusoid` disturbances (zeros if none);
* P[13:24], scratch arrays the kernels overwrite (so that a right-hand side allocates
  nothing): vectors (9, n), placements (2, n, 3, 3) and (2, n, 3), spatial vectors (7, n, 6),
  small vectors (9, 6), small matrices (2, 6, 6), the tip Jacobian (3, n), spatial matrices
  (1, n, 6, 6), the sample information (5,), a stage state (3 n,) and small 3x3 matrices
  (6, 3, 3). One P per simulation: two threads must not share one;
* P[24:26]: the address (1,) int of the chain function (`pegasus.integration.codegen`; 0
  when mi[2] is 0) and its mode (1,) (1: dynamics, 0: kinematics only).

Returns None when numba is missing or the model or the inputs are outside what the kernels
implement (then the "auto" method falls back to "fast").
"""

from __future__ import annotations

import logging
from typing import Any

import numpy as np

from pegasus.integration import codegen, kernels
from pegasus.integration.plant import _Plant, _sinusoid_params

logger = logging.getLogger(__name__)

_SIMPLE_AXES = {"X": (1.0, 0.0, 0.0), "Y": (0.0, 1.0, 0.0), "Z": (0.0, 0.0, 1.0)}


def _kernel_params(plant: _Plant, generated: bool = False) -> tuple[Any, ...] | None:
    """The arrays the compiled kernels read, or None if the model or inputs are unsupported.

    generated: use the chain's generated dynamics (`pegasus.integration.codegen`) in the
    right-hand side and the sample information instead of the generic recursive kernels
    (needs numba; compiles on first use of a robot, cached on disk).
    """
    model, n = plant.model, plant.n
    ji = np.zeros((n, 2), dtype=np.int64)
    jA = np.zeros((n, 3))
    jR = np.zeros((n, 3, 3))
    jP = np.zeros((n, 3))
    inert = np.zeros((n, 6, 6))
    for j in range(1, model.njoints):
        jm = model.joints[j]
        sn = jm.shortname()
        if jm.nq not in (1, 2) or jm.nv != 1 or jm.idx_v != j - 1:
            return None
        # a continuous joint (nq = 2: Pinocchio's cos, sin) is a revolute joint of the angle
        # state for the kernels, which never see Pinocchio's configuration
        if sn in ("JointModelRevoluteUnaligned", "JointModelPrismaticUnaligned",
                  "JointModelRevoluteUnboundedUnaligned"):
            axis = np.asarray(jm.extract().axis, dtype=float)
            kind = 0 if "Revolute" in sn else 1
        elif len(sn) == 14 and sn[:13] == "JointModelRUB" and sn[13] in "XYZ":
            axis = np.array(_SIMPLE_AXES[sn[13]])
            kind = 0
        elif len(sn) == 12 and sn[:11] in ("JointModelR", "JointModelP") and sn[11] in "XYZ":
            axis = np.array(_SIMPLE_AXES[sn[11]])
            kind = 0 if sn[10] == "R" else 1
        else:
            return None
        ji[j - 1] = (model.parents[j] - 1, kind)
        jA[j - 1] = axis
        jR[j - 1] = model.jointPlacements[j].rotation
        jP[j - 1] = model.jointPlacements[j].translation
        inert[j - 1] = model.inertias[j].matrix()
    frame = model.frames[plant.fid]
    fj = int(frame.parentJoint) - 1
    if fj < 0:
        return None
    anc = np.zeros(n, dtype=np.bool_)
    j = fj
    while j >= 0:
        anc[j] = True
        j = int(ji[j, 0])
    w1 = _sinusoid_params(plant.w1, n)
    w2 = _sinusoid_params(plant.w2, n)
    if w1 is None or w2 is None:
        return None
    mf = np.zeros(11)
    mf[0:3] = model.gravity.linear
    if plant.wall is not None:
        mf[3:6] = plant.wn
        mf[6:9] = plant.wp
        mf[9] = plant.k
        mf[10] = plant.c
    mi = np.array(
        [
            fj,
            plant.wall is not None,
            generated,
            plant.friction is not None,
            plant.w1 is not None,
            plant.w2 is not None,
            plant.identity,
        ],
        dtype=np.int64,
    )
    Tm = np.array([plant.T, plant.T_inv, plant.T_inv_T], dtype=float)
    frc = np.zeros((3, n))
    if plant.friction is not None:
        frc[0], frc[1], frc[2] = plant.s0, plant.s1, plant.s1_fc
    fp = np.array(frame.placement.translation, dtype=float)
    workspace = (
        np.zeros((9, n)),
        np.zeros((2, n, 3, 3)),
        np.zeros((2, n, 3)),
        np.zeros((7, n, 6)),
        np.zeros((9, 6)),
        np.zeros((2, 6, 6)),
        np.zeros((3, n)),
        np.zeros((1, n, 6, 6)),
        np.zeros(5),
        np.zeros(3 * n),
        np.zeros((6, 3, 3)),
    )
    if not kernels.numba_available():
        return None
    P = (ji, jA, mi, fp, mf, anc, inert, Tm, frc, w1, w2, jR, jP, *workspace)
    chain = np.zeros(1, dtype=np.int64)
    if generated:
        try:
            chain[0] = codegen.chain_dynamics(P).address
        except Exception as exc:  # noqa: BLE001 - any failure: the generic kernels still work
            logger.warning(
                "generated chain dynamics unavailable (%s: %s); using the generic kernels "
                "(set PEGASUS_CACHE_DIR to a writable directory, or pass "
                "IntegratorOptions(generated_dynamics=False) to silence this)",
                type(exc).__name__, exc,
            )
            mi[2] = 0
    return (*P, chain, np.zeros(1))

