"""Keep BLAS single-threaded: pegasus's matrices are 3 to 14 wide.

On such sizes a multithreaded OpenBLAS spends its time waking threads; on a loaded 2-core
machine a 12 x 12 triangular solve measured 11 ms with threads and 0.14 ms without, and the
H-infinity synthesis 1.5 s against 0.21 s. pegasus therefore asks for one BLAS thread when it is
imported: through the environment (for BLAS libraries not loaded yet) and through threadpoolctl
(for those already loaded).
Set ``PEGASUS_BLAS_THREADS`` (an integer, or "keep" to leave BLAS alone) to override.
"""

from __future__ import annotations

import os
import sys

_VARS = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


def limit_blas_threads() -> None:
    """Limit BLAS to ``PEGASUS_BLAS_THREADS`` threads (default 1) for this process."""
    setting = os.environ.get("PEGASUS_BLAS_THREADS", "1")
    if setting == "keep":
        return
    try:
        n = max(1, int(setting))
    except ValueError:
        n = 1
    # libraries loaded later (scipy's own OpenBLAS) read the environment when they load
    for var in _VARS:
        os.environ.setdefault(var, str(n))
    if "numpy" not in sys.modules:
        return
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:  # pragma: no cover - a runtime dependency
        return
    threadpool_limits(limits=n, user_api="blas")
