"""Memory a simulation will need, estimated before it starts (refused with the estimate).

A run records one row per control sample (t, q, v, z, tau, force, gap, tip, flag) plus the
controller's telemetry. Measured on 1 s runs at 1 kHz (``SimulationResult`` array bytes per
control sample): 257 B for the 3-joint Pegasus arm with SMC + H-infinity, 177 B with PD,
449 B for the 6-joint UR5 with SMC + H-infinity, i.e. about 65 n + 60 bytes. The recorder
grows its buffers by blocks and the result copies them once, so the peak is taken as twice
16 (4 n + 4) bytes per sample, an upper bound of the measured figures (512 B for n = 3).
"""

from __future__ import annotations

import os

from pegasus.errors import ParameterError


def run_bytes(samples: float, n: int) -> float:
    """Peak memory [bytes] of a run of ``samples`` control samples of an n-joint robot."""
    return float(samples) * 2 * 16 * (4 * n + 4)


def physical_memory() -> int | None:
    """The machine's memory [bytes], or None where it cannot be read."""
    try:
        return int(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):  # pragma: no cover - not POSIX
        return None


def check_run_memory(duration: float, rate: float, n: int) -> None:
    """Refuse a run whose record would need more than half the machine's memory."""
    need = run_bytes(duration * rate, n)
    mem = physical_memory()
    if mem is not None and need > mem / 2:
        raise ParameterError(
            f"a {duration:g} s run at {rate:g} Hz records {duration * rate:.3g} control "
            f"samples, about {need / 1e9:.3g} GB for this {n}-joint robot (the machine has "
            f"{mem / 1e9:.3g} GB): shorten the run or lower the control rate"
        )
