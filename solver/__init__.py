"""The numerics of one scene: a Kirchhoff rod in Stokes flow driven by a rotary motor.

Dense linear algebra (LU factorisations, eigenvalues of the (6M)^2 Jacobian) runs on one
BLAS thread: measured on this 2-core machine under load, OpenBLAS's own threads made an
LU of 864 x 864 ten times slower (0.32 s against 0.033 s) and eig six times (5.3 s
against 0.93 s), and a sweep already runs one process per core. WHIRL_BLAS_THREADS sets
another count (0: leave OpenBLAS's default).
"""

import os as _os

_n = int(_os.environ.get("WHIRL_BLAS_THREADS", "1"))
if _n > 0:
    # before numpy loads OpenBLAS (the process's first import of solver) ...
    _os.environ.setdefault("OPENBLAS_NUM_THREADS", str(_n))
    try:  # ... and after, when numpy was imported first (a notebook)
        from threadpoolctl import threadpool_limits as _limits

        _limits(limits=_n, user_api="blas")
    except ImportError:  # pragma: no cover - a dependency; the env variable still helps
        pass
