"""One BLAS thread per process by default: the toolkit's work is many small matrices.

A batched product of 9×9 or 10×320 matrices is far too small to share between
threads; with the default BLAS thread pool each call pays for waking it, and on
a busy machine the command line ran 2.7–3.9× slower (issue 11). Sweeps get
their parallelism from processes (``--jobs``) instead.

``STAGEDECOUPLE_THREADS`` overrides the default: a whole number of BLAS
threads, or ``0`` to leave the BLAS libraries their own default. When it is
not set but one of the usual variables (``OPENBLAS_NUM_THREADS``, …) is, that
choice is the user's and is kept.
"""

from __future__ import annotations

import os
import sys
from typing import Any

ENV = "STAGEDECOUPLE_THREADS"
"""The variable that sets the number of BLAS threads of the command line (0: BLAS default)."""

BLAS_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS",
                  "BLIS_NUM_THREADS", "VECLIB_MAXIMUM_THREADS", "NUMEXPR_NUM_THREADS")
"""What BLAS libraries (and the worker processes, which inherit them) read."""

_limits: list[Any] = []  # keeps the threadpoolctl limiter alive for the life of the process


def requested_threads(environ: dict[str, str] | None = None) -> int | None:
    """The BLAS threads asked for: ``STAGEDECOUPLE_THREADS``, else 1; None means no limit.

    Examples
    --------
    >>> requested_threads({}), requested_threads({"STAGEDECOUPLE_THREADS": "3"})
    (1, 3)
    >>> requested_threads({"STAGEDECOUPLE_THREADS": "0"}) is None
    True
    >>> requested_threads({"OMP_NUM_THREADS": "4"}) is None     # the user's own setting
    True
    """
    env = os.environ if environ is None else environ
    text = env.get(ENV, "").strip()
    if not text:
        return None if any(v in env for v in BLAS_VARIABLES) else 1
    try:
        value = int(text)
    except ValueError:
        raise ValueError(f"{ENV} must be a whole number of threads (0: the BLAS default), "
                         f"got {text!r}") from None
    if value < 0:
        raise ValueError(f"{ENV} must be 0 or more, got {value}")
    return value or None


def limit_blas_threads() -> int | None:
    """Apply :func:`requested_threads` to this process and to the processes it starts.

    The environment variables reach worker processes (spawned ones read them) and a
    BLAS not loaded yet; :mod:`threadpoolctl` limits the libraries already loaded.
    Returns the limit applied (None: none).
    """
    threads = requested_threads()
    if threads is None or _limits:  # none asked for, or applied already in this process
        return threads
    for name in BLAS_VARIABLES:
        os.environ[name] = str(threads)
    if "numpy" in sys.modules or "scipy" in sys.modules:  # a BLAS may be loaded already
        from threadpoolctl import threadpool_limits

        _limits.append(threadpool_limits(limits=threads, user_api="blas"))
    else:  # it will read the variables when it loads; nothing more to import at start-up
        _limits.append(None)
    return threads
