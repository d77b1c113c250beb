"""The fixed layouts of the small arrays the compiled loop and Python share, by name.

The kernels exchange a few small arrays with `pegasus.integration.run_loop._Run` (numba
code cannot return objects without allocating): the step counters, the sample information
at a state, the generated chain function's constants and mode flag. Their entries are read
and written through the names below, never by bare index; numba freezes these module
constants into the compiled code. The step workspace and the record blocks are named tuples.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

# step counters: int64 array (N_COUNTERS,), `_Run.ctr`, advanced by `_k_advance`
STEPS = 0  #: accepted and rejected Dormand-Prince steps
REJECTED_STEPS = 1  #: rejected steps
VELOCITY_REVERSALS = 2  #: steps cut at a Dahl |v| kink
RHS_EVALUATIONS = 3  #: right-hand-side evaluations
N_COUNTERS = 4

# sample information at a state: float64 array (SAMPLE_INFO_SIZE,), `_Run.sinfo`,
# `PlantArrays.sample_info`, a record row's sample columns (`_k_sample_info`)
GAP = 0  #: signed distance of the tip to the wall [m] (inf without a wall)
FORCE = 1  #: wall force magnitude [N] (0 out of contact)
TIP = 2  #: first of the tip's three world coordinates [m]: TIP, TIP + 1, TIP + 2
SAMPLE_INFO_SIZE = 5

# the generated chain function's constants: float64 (CHAIN_CONSTANTS_SIZE,),
# `PlantArrays.chain_constants` (`pegasus.integration.chain_emitter`)
GRAVITY = 0  #: gravity vector [m/s^2], 3 entries
WALL_NORMAL = 3  #: wall normal (world, out of the wall), 3 entries
WALL_POINT = 6  #: a point of the wall plane [m], 3 entries
WALL_STIFFNESS = 9  #: k [N/m]
WALL_DAMPING = 10  #: c [N s/m]
CHAIN_CONSTANTS_SIZE = 11

# the generated chain function's mode: float64 array (1,), `PlantArrays.chain_mode`
MODE = 0  #: the entry that holds the mode
MODE_SAMPLE_INFO = 0.0  #: kinematics and wall only (the sample information)
MODE_DYNAMICS = 1.0  #: also the articulated-body algorithm (the right-hand side)


class StepWorkspace(NamedTuple):
    """Scratch of one Dormand-Prince step (`_k_advance`): the candidate state and its stages.

    Attributes:
        y_new: the step's end state, shape (3 n,).
        f_new: dy/dt there, shape (3 n,).
        stages: the seven stage derivatives, shape (7, 3 n).
    """

    y_new: FloatArray
    f_new: FloatArray
    stages: FloatArray


class RecordBlock(NamedTuple):
    """The rows `_k_samples` writes for the record, one per control sample.

    Attributes:
        t: sample times [s], shape (rows,).
        y: states (q, v, z), shape (rows, 3 n).
        tau: torques held from each sample [N m], shape (rows, n).
        info: sample information (layout above), shape (rows, SAMPLE_INFO_SIZE).
        telemetry: the law's telemetry row, shape (rows, n_telemetry).
        measured_force: the force sensor's reading the law got [N], shape (rows, 3).
    """

    t: FloatArray
    y: FloatArray
    tau: FloatArray
    info: FloatArray
    telemetry: FloatArray
    measured_force: FloatArray
