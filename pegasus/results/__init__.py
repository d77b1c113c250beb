"""Result files: save a `SimulationResult` to a compressed ``.npz`` and load it back.

A result file is a ``numpy.savez_compressed`` archive without pickles (it is read with
``allow_pickle=False``, so loading a file cannot execute code). It holds:

* every array of the result (``t``, ``q``, ``v``, ``friction_state``, ``tau``,
  ``contact_force``, ``gap``, ``tip_position``, ``is_sample``), bit for bit;
* the telemetry arrays and the contact events (kind, time, tip velocity, normal velocity,
  force, q, max_gap_after), one array per field;
* a JSON header (``__pegasus_result__``) with the format name and version, the pegasus,
  Pinocchio and NumPy versions, the creation date (UTC, ISO 8601), the noise seed of the
  scenario, how to rebuild the robot (bundled Pegasus, URDF path or example-robot-data name,
  tip frame, coordinate map, gravity), the wall (point, normal, stiffness, damping), the control
  rate, ``info``, ``status`` and the JSON-able ``metadata`` (the scenario's TOML text among
  them); array-valued metadata (``q_d``) are stored as arrays.

Floats survive exactly: arrays are stored in binary and the header's floats are written with
``repr`` (shortest round-trip). `load_result` rebuilds the robot and the wall from their
description, so a loaded result can be plotted or animated without re-simulating; pass
``robot=`` if its URDF has moved. A truncated, corrupted or foreign file raises
`pegasus.errors.ResultError` naming the file and the problem.

The package has one module per concept: :mod:`~pegasus.results.format` (the file format and
the checks of what is read), :mod:`~pegasus.results.save` and :mod:`~pegasus.results.load`.
"""

from __future__ import annotations

from pegasus.results.format import FORMAT_NAME, FORMAT_VERSION, HEADER_KEY
from pegasus.results.load import load_result
from pegasus.results.save import describe_robot, save_result

__all__ = [
    "FORMAT_NAME",
    "FORMAT_VERSION",
    "HEADER_KEY",
    "describe_robot",
    "load_result",
    "save_result",
]
