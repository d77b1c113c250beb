"""Linear H-infinity synthesis for the attenuator u_inf of eqs (29)-(36).

The paper designs u_inf for the linearisation (29)-(30) of the sliding dynamics (18)
with the two Riccati equations (31)-(32) (and their epsilon-perturbed forms (33)-(34)),
then realises the central controller (35)-(36). This package provides:

* :class:`HinfPlant`: the standard plant (29) with D11 = 0 and D22 = 0, in the
  normalised form the paper's formulas assume (D12^T C1 = 0, D12^T D12 = I,
  B1 D21^T = 0, D21 D21^T = I; notes E29).
* :func:`reduced_design_model`: the well-posed 6-state (x2, x3) design of notes E32 (the
  recommended one) and :func:`paper_full_plant`: the paper's literal 12-state plant
  (26)-(30) with f1 corrected (E28). The latter is neither stabilisable nor detectable
  (E31), so :func:`hinf_synthesis` rejects it with an explanation.
* :func:`pbh_report`: Popov-Belevitch-Hautus tests listing the offending modes.
* :func:`hinf_synthesis`: gamma_min by bisection on the DGKF conditions, then P_eps
  (eq 33) and Z_eps (eq 34, with the transposition typos of the paper corrected, notes
  E33: B1 B1^T and C2^T C2), the A1/A2 stability checks and the central controller.
* :func:`hinf_norm`: the H-infinity norm of a stable state-space system by the
  Bruinsma-Steinbuch / Boyd-Balakrishnan Hamiltonian iteration.

All matrices are float64 numpy arrays; states, inputs and outputs are in the units of
the design model (rad, rad/s, N m, see :func:`reduced_design_model`).

The package has one module per concept: :mod:`~pegasus.control.hinf.plant` (the design
model), :mod:`~pegasus.control.hinf.riccati` (the Riccati equations and the gamma
bisection), :mod:`~pegasus.control.hinf.diagnostics` (PBH, regularity, the H-infinity
norm) and :mod:`~pegasus.control.hinf.synthesis` (the synthesis and its result).
"""

from __future__ import annotations

from pegasus.control.hinf.diagnostics import PbhMode, PbhReport, hinf_norm, pbh_report
from pegasus.control.hinf.plant import HinfPlant, paper_full_plant, reduced_design_model
from pegasus.control.hinf.synthesis import HinfSynthesis, hinf_synthesis

__all__ = [
    "HinfPlant",
    "HinfSynthesis",
    "PbhMode",
    "PbhReport",
    "hinf_norm",
    "hinf_synthesis",
    "paper_full_plant",
    "pbh_report",
    "reduced_design_model",
]
