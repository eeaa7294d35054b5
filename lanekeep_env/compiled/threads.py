"""numba, where the ``fast`` extra brings it, and the threads a parallel kernel runs on.

A parallel kernel runs on `kernel_threads` threads, the cores that no other process is running
on right now (at least one), so that it does not oversubscribe a shared machine.
``LANEKEEP_NUM_THREADS=k`` fixes the count; numba's ``NUMBA_NUM_THREADS`` caps it. Without
numba, ``numba`` is None and callers keep to numpy (`require_numba` says which extra to
install).
"""

from __future__ import annotations

import itertools
import math
import os
import secrets
import time
from typing import Any

try:
    import numba
    from numba.core import bytecode
except ImportError:  # the `fast` extra is not installed
    numba = None  # type: ignore[assignment]
else:
    # numba names each compiled function `qualname$N`, N from a counter that starts at 1 in
    # every process. A loop loaded from the disk cache (`agents.evaluation.source_cache`)
    # brings the names of the process that compiled it, so two loops compiled by two processes
    # and loaded into a third could share a name for two different closures
    # (`kernel.<locals>.block$N`), and the second was linked to the first's code: a fused LCCBF
    # cell returned the unfiltered car's statistics. A random 48-bit start keeps every process's
    # names apart.
    bytecode.FunctionIdentity._unique_ids = itertools.count(secrets.randbits(48) << 8)

PARALLEL_MIN_ITEMS = 4096
"""Below this many cars, one thread: handing work to more costs more than it saves."""
CARS_PER_TASK = 1024
"""Cars a thread takes at a time in `batch_filter` and the batch road kernels."""


def require_numba() -> Any:
    """numba, or an ImportError naming the extra that brings it."""
    if numba is None:
        raise ImportError("compiled kernels need numba: pip install 'lanekeep-lag[fast]'")
    return numba


_running_cache: list[float] = [-math.inf, 0.0]  # [time of the last look, cores free then]


def free_cores() -> int:
    """Cores of this process's affinity set that no other task is running on (at least 1).

    Reads the kernel's count of running tasks (Linux ``/proc/stat``) less this process's own
    running threads (`_running_here`): numba's OpenMP workers spin for a while after each
    parallel region, and counted as others they had the next kernel of a vector env's step run
    on one thread (the fused evaluation at half its speed beside a curved vector env). Elsewhere
    the 1-minute load average stands in. Looked up at most once a second.
    """
    now = time.monotonic()
    if now - _running_cache[0] < 1.0:
        return int(_running_cache[1])
    available = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else 1
    try:
        with open("/proc/stat") as f:
            running = next(int(x.split()[1]) for x in f if x.startswith("procs_running"))
        others = running - _running_here()
    except (OSError, StopIteration, ValueError):
        others = math.floor(os.getloadavg()[0]) if hasattr(os, "getloadavg") else 0
    _running_cache[:] = [now, max(1, min(available, available - others))]
    return int(_running_cache[1])


def _running_here() -> int:
    """This process's threads that are running now (the caller among them), at least 1: the
    ``R`` states of ``/proc/self/task/*/stat``."""
    try:
        tasks = os.listdir("/proc/self/task")
    except OSError:
        return 1
    running = 0
    for task in tasks:
        try:
            with open(f"/proc/self/task/{task}/stat") as f:
                state = f.read().rsplit(")", 1)[1].split()[0]  # after the command's name
        except (OSError, IndexError):  # the thread ended meanwhile
            continue
        running += state == "R"
    return max(running, 1)


def kernel_threads(items: int) -> int:
    """Threads for a parallel kernel over ``items`` cars or episodes (see the module doc)."""
    cap = require_numba().config.NUMBA_NUM_THREADS
    fixed = os.environ.get("LANEKEEP_NUM_THREADS")
    if fixed is not None:
        if not fixed.isdigit() or int(fixed) < 1:
            raise ValueError(f"LANEKEEP_NUM_THREADS={fixed!r}: must be a positive integer")
        return min(int(fixed), cap)
    return 1 if items < PARALLEL_MIN_ITEMS else min(free_cores(), cap)
