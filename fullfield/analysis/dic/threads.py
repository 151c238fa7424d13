"""Whether a numba parallel region pays for its launch.

What it costs to start one parallel region depends on numba's threading layer. OpenMP and
TBB keep their workers spinning between regions: an empty region cost 4 us here, a real one
lost up to 0.05 ms to waking and balancing the threads. The workqueue layer wakes its workers
each time: an empty region cost 40-70 us, a 75 us gradient took 0.23 ms on two threads, and a
1.5 ms kernel gained nothing from the second thread. Numba falls back to workqueue when it is
asked for a fork-safe layer and TBB is not installed, which pyIDI does when it is imported
first, so a process may run either.

A `track` call of a few milliseconds (75 frames of 58 points) starts half a dozen regions.
Each kernel that splits its work among threads (the reference's gradient and prefilter, its
subsets, a chunk's float copy) runs serially when `worth_threads` says the split does not pay;
its tasks are independent points, rows or frames, so the result is the same to the bit. (The
tracking kernels always run on the threads: compiled without ``parallel=True`` the same code
measured 16 % slower on one thread, numba marks a parallel region's arrays as not aliased.)
"""
from __future__ import annotations

import numba

__all__ = ["LAUNCH_S", "launch_cost", "worth_threads"]

#: Seconds one parallel region costs over its work, per threading layer (measured on a shared
#: 2-core machine; numba reports the layer once its threads have started).
LAUNCH_S = {"omp": 5e-5, "tbb": 5e-5, "workqueue": 2e-4}


def launch_cost() -> float:
    """Seconds a parallel region costs to start in this process's threading layer.

    Returns
    -------
    float
        From `LAUNCH_S` (the dearest for a layer not listed there). Starts numba's threads if
        they are not running yet: the layer is chosen then.
    """
    numba.get_num_threads()
    return LAUNCH_S.get(numba.threading_layer(), max(LAUNCH_S.values()))


def worth_threads(serial_s: float, tasks: int | None = None) -> bool:
    """Whether work of `serial_s` seconds on one thread is faster split among numba's threads.

    Parameters
    ----------
    serial_s : float
        The work's estimated time on one thread, s (each kernel's own measured cost per item).
    tasks : int, optional
        How many parallel tasks the work splits into, when fewer threads than numba's could
        share it (frames of a chunk, say).

    Returns
    -------
    bool
        True when the time the other threads save exceeds the launch (`launch_cost`).
    """
    threads = numba.get_num_threads()
    if tasks is not None:
        threads = min(threads, tasks)
    return threads > 1 and serial_s * (1.0 - 1.0 / threads) > launch_cost()
