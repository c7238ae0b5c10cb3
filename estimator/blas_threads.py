"""One BLAS thread per process: set before numpy is first imported.

Every matrix here is at most 5 x 5, where a threaded BLAS gains nothing, and OpenBLAS's threads
spin after each call: in a closed-loop flight they used about a sixth of a core beside the main
thread. Two campaign workers on two cores then compete with four spinning threads;
with one BLAS thread, `scripts/bench_campaign.py`'s pool of 2 flew 232 and 247 flights/min
against 201 and 205. A value the user set is kept.
"""

from __future__ import annotations

import os

VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


def limit() -> None:
    for name in VARIABLES:
        os.environ.setdefault(name, "1")
