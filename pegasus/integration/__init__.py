"""The machinery behind `pegasus.simulate` (private; the public API is `pegasus.simulator`).

* `tableau`: the Dormand-Prince 5(4) coefficients;
* `dopri`: one Dormand-Prince step, contact-event location and Dahl velocity reversals
  (pure Python);
* `plant`: the plant's right-hand side, eqs 1-6, with Pinocchio;
* `kernels`: the same plant and integrator as numba kernels (numba imported on first use);
* `kernel_params`: the packing of a plant into the arrays the kernels read;
* `recorder`: the rows of a run, stacked into the columns of a `SimulationResult`.
"""
