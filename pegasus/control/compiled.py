"""Your own controller at compiled speed: a law as a numba function the compiled loop calls.

A compiled law is a function ``law(params, state, sample, tau) -> None``:

* ``params``: its parameters, a `typing.NamedTuple` of floats, ints, bools and numpy
  arrays (read by name inside the law: ``params.kp``); arrays in it may serve as scratch;
* ``state``: its state, a float64 array the law advances in place (length 0 if it has none);
* ``sample``: what the controller reads at sample k, a `Sample` (below): the time, the
  measured positions and, for full-state laws, the true velocity and Dahl state, and the
  measured contact force at the tip (world axes);
* ``tau``: the torque (n,) [N m] it writes, held by the simulator over the sample period.

`CompiledController` wraps such a law into a `pegasus.control.base.Controller`. With the
default compiled integrator, `pegasus.simulate` runs it inside the compiled sample loop
(`pegasus.integration.kernels._k_samples`): no Python per sample, and nothing in pegasus to
change. The paper's law (`pegasus.integration.kernels._k_smc`, driven by a
`pegasus.control.sliding_mode.SlidingModeController`) goes through the same door. Called as a
Python object (`torque`, or with the "reference" method) the same compiled function runs.

A plain Python function is compiled with ``numba.njit`` on first use; decorate it yourself
(``@numba.njit(cache=True)`` in a module) to keep its compiled code on disk. The loop itself
is specialised for each law once per process (numba's disk cache cannot key a loop that takes
a function, so that specialisation is compiled in memory, about a second).

Example (a PD law on the measured positions and their backward difference)::

    class PD(NamedTuple):
        q_d: np.ndarray; kp: np.ndarray; kd: np.ndarray; Ts: float

    @numba.njit
    def pd_law(p, state, sample, tau):     # state: the previous q
        for i in range(tau.shape[0]):
            v = (sample.q[i] - state[i]) / p.Ts
            tau[i] = -p.kp[i] * (sample.q[i] - p.q_d[i]) - p.kd[i] * v
            state[i] = sample.q[i]

    ctrl = CompiledController(pd_law, PD(q_d, kp, kd, 1e-3), n=3, state=q0)
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pegasus.control.base import Controller, Measurement
from pegasus.errors import ParameterError, ShapeError

FloatArray = NDArray[np.float64]


class Sample(NamedTuple):
    """What a compiled law reads at one control sample (built by the loop, no allocation).

    Attributes:
        t: sample time [s].
        q: measured joint positions q + w0 [rad], shape (n,).
        v: true joint velocities [rad/s], shape (n,): a full-state law's input only.
        z: true Dahl friction state [N m], shape (n,): a full-state law's input only.
        measured_force: the measured contact force at the tip [N], shape (3,), world axes:
            the force the wall exerts on the tip (along the real wall's outward normal in
            contact, 0 out of contact), as the run's force sensor reads it. Project it on
            your model's wall normal for the normal force.
        sample_time: the control period Ts [s].
    """

    t: float
    q: FloatArray
    v: FloatArray
    z: FloatArray
    measured_force: FloatArray
    sample_time: float


class CompiledController(Controller):
    """A compiled law as a `Controller` (see the module docstring for the law's signature).

    Args:
        law: ``law(params, state, sample, tau)``, a numba ``njit`` function (a Python
            function is compiled with ``numba.njit`` here).
        params: the law's parameters, a `typing.NamedTuple` (numba reads its fields by name).
        n: number of joints.
        state: the law's initial state (float64 array; copied, restored at every `reset`);
            None for a law without state.
    """

    def __init__(self, law: Any, params: Any, n: int, state: ArrayLike | None = None) -> None:
        if not (isinstance(params, tuple) and hasattr(params, "_fields")):
            raise ParameterError(
                f"CompiledController params must be a typing.NamedTuple, got "
                f"{type(params).__name__}; define class Params(NamedTuple): ... and pass "
                "Params(...)"
            )
        if not isinstance(n, int) or n < 1:
            raise ParameterError(f"CompiledController n must be an int >= 1, got {n!r}")
        self.law = _as_compiled(law)
        self.params = params
        self.n = n
        init = np.zeros(0) if state is None else np.array(state, dtype=float).ravel()
        self.initial_state = init.copy()
        self.state = init.copy()
        self.tele = np.zeros(0)  # the loop's telemetry row: none for a user's law
        self._tau = np.zeros(n)

    def reset(self, measurement: Measurement) -> None:
        """Restore the initial state."""
        self.state[:] = self.initial_state

    def torque(self, measurement: Measurement) -> FloatArray:
        """The same compiled law, called from Python (one sample)."""
        self.law(self.params, self.state, sample_of(measurement), self._tau)
        return self._tau.copy()


def sample_of(m: Measurement) -> Sample:
    """The `Sample` of a Python `Measurement` (float64 arrays, as the compiled loop gives).

    A v or friction_state that is not an array like q (an output-feedback measurement may
    leave them out) is given as zeros: an output-feedback law must not read them. A
    measured_force that is not of shape (3,) is a `ShapeError`.
    """
    q = np.ascontiguousarray(m.q, dtype=float)

    def like_q(x: Any) -> FloatArray:
        if x is None or np.shape(x) != q.shape:
            return np.zeros_like(q)
        return np.ascontiguousarray(x, dtype=float)

    f = np.ascontiguousarray(m.measured_force, dtype=float)
    if f.shape != (3,):
        raise ShapeError(
            f"measurement.measured_force must have shape (3,) (world axes, N), got {f.shape}"
        )
    return Sample(float(m.t), q, like_q(m.v), like_q(m.friction_state), f,
                  float(m.sample_time))


def _as_compiled(law: Any) -> Any:
    """``law`` if it is a numba dispatcher, else ``numba.njit(law)``; a typed error if neither."""
    import numba
    from numba.core.registry import CPUDispatcher

    if isinstance(law, CPUDispatcher):
        return law
    if callable(law):
        return numba.njit(law)
    raise ParameterError(f"CompiledController law must be a function, got {type(law).__name__}")
