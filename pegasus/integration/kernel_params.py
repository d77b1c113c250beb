"""Packing of a plant into the named arrays the compiled kernels read (`PlantArrays`).

One `PlantArrays` per simulation (its scratch arrays are overwritten by the kernels, so two
threads must not share one). The code generator of a robot's chain
(`pegasus.integration.codegen`) reads the chain's constants by name, from a `ChainModel`
(before the plant's arrays exist) or from the same fields of a `PlantArrays`; the kernels
read the named fields only. `PlantArrays` has no field the kernels do not read: numba builds a
Python wrapper that unboxes every field for each kernel Python calls, and passes the
tuple flattened, field by field, at every call (docs/notes-perf.md, sixth pass).

`_kernel_params` returns None when the model or the inputs are outside what the kernels
implement (joints other than revolute / prismatic / continuous on one axis each, a tip frame
on the base, disturbances other than `Sinusoid`).
"""

from __future__ import annotations

import logging
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from pegasus.integration import codegen, kernels
from pegasus.integration import layouts as L
from pegasus.integration.plant import _Plant, _sinusoid_params

logger = logging.getLogger(__name__)

FloatArray = NDArray[np.float64]

_SIMPLE_AXES = {"X": (1.0, 0.0, 0.0), "Y": (0.0, 1.0, 0.0), "Z": (0.0, 0.0, 1.0)}


IntArray = NDArray[np.int64]


class ChainModel(NamedTuple):
    """The chain's constants the code generator reads (`pegasus.integration.codegen`).

    The fields of the same names in `PlantArrays` (which the generator also accepts): parent
    (n,) int (-1: the base), prismatic (n,) bool, axis (n, 3), inertia (n, 6, 6),
    placement_R (n, 3, 3), placement_p (n, 3) [m], chain_constants (11,)
    (`pegasus.integration.layouts`), tip_joint, tip_offset (3,) [m], supports_tip (n,) bool.
    """

    parent: IntArray
    prismatic: Any
    axis: FloatArray
    inertia: FloatArray
    placement_R: FloatArray
    placement_p: FloatArray
    chain_constants: FloatArray
    tip_joint: int
    tip_offset: FloatArray
    supports_tip: Any


class PlantArrays(NamedTuple):
    """The plant as the kernels read it (n joints; SI units, URDF coordinates unless said).

    Model: axis (n, 3), tip_offset (3,) [m] in the tip joint, chain_constants (11,)
    (gravity, wall normal, wall point, k, c: the generated chain function's constants),
    supports_tip (n,) bool, inertia (n, 6, 6) (Pinocchio's [f; n] convention),
    placement_R (n, 3, 3), placement_p (n, 3) [m] in the parent, parent (n,) int (-1: the
    base), prismatic (n,) bool, tip_joint, has_wall, generated (the chain's generated
    dynamics), has_friction, has_w1, has_w2, identity (q_urdf = q), gravity (3,) [m/s^2],
    wall_normal, wall_point [m], wall_stiffness [N/m], wall_damping [N s/m], T, T_inv,
    T_inv_T (q_urdf = T q), sigma0 [N m s/rad], sigma1 [N m/rad], sigma1_fc (sigma1 / Fc)
    of the Dahl model (eqs 4-5), the Sinusoid disturbances w1 (torque) and w2 (friction)
    as amplitude,
    omega, phase and offset per joint, chain_address (the generated function's address,
    0 if none). The rest is scratch the kernels overwrite (nothing here allocates).
    """

    axis: FloatArray
    tip_offset: FloatArray
    chain_constants: FloatArray
    supports_tip: Any
    inertia: FloatArray
    placement_R: FloatArray
    placement_p: FloatArray
    parent: IntArray
    prismatic: Any
    tip_joint: int
    has_wall: bool
    generated: bool
    has_friction: bool
    has_w1: bool
    has_w2: bool
    identity: bool
    gravity: FloatArray
    wall_normal: FloatArray
    wall_point: FloatArray
    wall_stiffness: float
    wall_damping: float
    T: FloatArray
    T_inv: FloatArray
    T_inv_T: FloatArray
    sigma0: FloatArray
    sigma1: FloatArray
    sigma1_fc: FloatArray
    w1_amplitude: FloatArray
    w1_omega: FloatArray
    w1_phase: FloatArray
    w1_offset: FloatArray
    w2_amplitude: FloatArray
    w2_omega: FloatArray
    w2_phase: FloatArray
    w2_offset: FloatArray
    chain_address: int
    # scratch, joint vectors (n,)
    q_urdf: FloatArray
    v_urdf: FloatArray
    tau_total: FloatArray
    z_rate: FloatArray
    a_urdf: FloatArray
    aba_D: FloatArray
    aba_u: FloatArray
    tau_urdf: FloatArray
    tau_contact: FloatArray
    # scratch, placements: in the parent (R_parent, p_parent) and in the world
    R_parent: FloatArray
    R_world: FloatArray
    p_parent: FloatArray
    p_world: FloatArray
    # scratch, spatial vectors per body (n, 6)
    body_velocity: FloatArray
    body_bias_acc: FloatArray
    body_bias_force: FloatArray
    aba_U: FloatArray
    motion_subspace: FloatArray
    body_acc: FloatArray
    body_force: FloatArray
    # scratch, small
    t3: FloatArray
    tip: FloatArray
    w3: FloatArray
    r3: FloatArray
    v6: FloatArray
    h6: FloatArray
    pa6: FloatArray
    ai6: FloatArray
    a0: FloatArray
    rot: FloatArray
    Ia6: FloatArray
    tip_jacobian: FloatArray
    body_inertia: FloatArray
    sample_info: FloatArray
    stage_state: FloatArray
    congruence_scratch: FloatArray
    chain_mode: FloatArray


def _kernel_params(plant: _Plant, generated: bool = False) -> PlantArrays | None:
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
    mf = np.zeros(L.CHAIN_CONSTANTS_SIZE)
    mf[L.GRAVITY : L.GRAVITY + 3] = model.gravity.linear
    if plant.wall is not None:
        mf[L.WALL_NORMAL : L.WALL_NORMAL + 3] = plant.wn
        mf[L.WALL_POINT : L.WALL_POINT + 3] = plant.wp
        mf[L.WALL_STIFFNESS] = plant.k
        mf[L.WALL_DAMPING] = plant.c
    Tm = np.array([plant.T, plant.T_inv, plant.T_inv_T], dtype=float)
    frc = np.zeros((3, n))
    if plant.friction is not None:
        frc[0], frc[1], frc[2] = plant.s0, plant.s1, plant.s1_fc
    fp = np.array(frame.placement.translation, dtype=float)
    if not kernels.numba_available():
        return None
    address = 0
    if generated:
        # the code generator reads the chain's constants by name
        chain = ChainModel(parent=ji[:, 0].copy(), prismatic=ji[:, 1] == 1, axis=jA,
                           inertia=inert, placement_R=jR, placement_p=jP, chain_constants=mf,
                           tip_joint=fj, tip_offset=fp, supports_tip=anc)
        try:
            address = int(codegen.chain_dynamics(chain).address)
        except Exception as exc:  # noqa: BLE001 - any failure: the generic kernels still work
            logger.warning(
                "generated chain dynamics unavailable (%s: %s); using the generic kernels "
                "(set PEGASUS_CACHE_DIR to a writable directory, or pass "
                "IntegratorOptions(generated_dynamics=False) to silence this)",
                type(exc).__name__, exc,
            )
            generated = False
    has_wall = plant.wall is not None
    has_friction = plant.friction is not None

    def z(*shape: int) -> FloatArray:
        return np.zeros(shape)

    return PlantArrays(
        axis=jA, tip_offset=fp, chain_constants=mf, supports_tip=anc, inertia=inert,
        placement_R=jR, placement_p=jP,
        parent=ji[:, 0].copy(), prismatic=ji[:, 1] == 1, tip_joint=fj,
        has_wall=has_wall, generated=bool(generated), has_friction=has_friction,
        has_w1=plant.w1 is not None, has_w2=plant.w2 is not None,
        identity=bool(plant.identity),
        gravity=mf[L.GRAVITY : L.GRAVITY + 3].copy(),
        wall_normal=mf[L.WALL_NORMAL : L.WALL_NORMAL + 3].copy(),
        wall_point=mf[L.WALL_POINT : L.WALL_POINT + 3].copy(),
        wall_stiffness=float(mf[L.WALL_STIFFNESS]), wall_damping=float(mf[L.WALL_DAMPING]),
        T=Tm[0].copy(), T_inv=Tm[1].copy(), T_inv_T=Tm[2].copy(),
        sigma0=frc[0].copy(), sigma1=frc[1].copy(), sigma1_fc=frc[2].copy(),
        w1_amplitude=w1[0].copy(), w1_omega=w1[1].copy(), w1_phase=w1[2].copy(),
        w1_offset=w1[3].copy(),
        w2_amplitude=w2[0].copy(), w2_omega=w2[1].copy(), w2_phase=w2[2].copy(),
        w2_offset=w2[3].copy(),
        chain_address=address,
        q_urdf=z(n), v_urdf=z(n), tau_total=z(n), z_rate=z(n), a_urdf=z(n), aba_D=z(n),
        aba_u=z(n), tau_urdf=z(n), tau_contact=z(n),
        R_parent=z(n, 3, 3), R_world=z(n, 3, 3), p_parent=z(n, 3), p_world=z(n, 3),
        body_velocity=z(n, 6), body_bias_acc=z(n, 6), body_bias_force=z(n, 6),
        aba_U=z(n, 6), motion_subspace=z(n, 6), body_acc=z(n, 6), body_force=z(n, 6),
        t3=z(3), tip=z(3), w3=z(3), r3=z(3), v6=z(6), h6=z(6), pa6=z(6), ai6=z(6), a0=z(6),
        rot=z(3, 3), Ia6=z(6, 6), tip_jacobian=z(3, n), body_inertia=z(n, 6, 6),
        sample_info=z(L.SAMPLE_INFO_SIZE), stage_state=z(3 * n), congruence_scratch=z(6, 3, 3),
        chain_mode=z(1),
    )
