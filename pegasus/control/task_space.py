"""Task-space terms for your own compiled law: J(q), G(q) and the tip at the measured q.

The door (`pegasus.control.compiled`) gives a law the measured q, the velocity and the contact
force; a Cartesian law also needs the arm's kinematics and gravity at every sample. Write
the law as a plain Python function calling `task_terms` (and, if you like, `velocity`,
`add_jt`, `add_null_space`), and compile it with `compile_law`: it binds these names to
their numba versions built on pegasus' compiled kernels (the same ones as the built-in
impedance, admittance and parallel laws). The parameters carry the packed model
(`packed_model(robot)`) and the scratch arrays of `scratch(n)`::

    class Params(NamedTuple):
        plant: Any; x_d: np.ndarray; k: float; d: float; qu: np.ndarray; ...  # scratch(n)

    def law(p, state, sample, tau):
        task_terms(p.plant, sample.q, p.qu, p.zero, p.hu, p.tip, p.Ju, p.J, p.g)
        ...  # tau = p.g + J^T f

    ctrl = CompiledController(compile_law(law), Params(packed_model(robot), ...), n=robot.n)

Shapes: tip (3,) [m], J (3, n) [m/rad] (world axes, pegasus' joint coordinates), g (n,)
[N m]; see `pegasus.control._task_space` for each function's arguments.
"""

from __future__ import annotations

from pegasus.control._task_space import _add_jt as add_jt
from pegasus.control._task_space import _add_null_space as add_null_space
from pegasus.control._task_space import _task_terms as task_terms
from pegasus.control._task_space import _velocity as velocity
from pegasus.control._task_space import compile_law, packed_model, scratch

__all__ = ["add_jt", "add_null_space", "compile_law", "packed_model", "scratch", "task_terms",
           "velocity"]
