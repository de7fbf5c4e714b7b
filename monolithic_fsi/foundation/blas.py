"""OpenBLAS's thread count for a block of small dense algebra (``one_blas_thread``).

numpy's and scipy's OpenBLAS start a thread per core for every call. On the small matrices of
this package (the coupling's model Jacobian, a few hundred unknowns; the finite wall's batched
element products of 27 x 81 blocks; SuperLU's supernodes) a second thread saves little on an idle
machine, and when other work keeps the other core busy the threads wait for each other at every
call: the model Jacobian's LU became tens of times slower, the finite wall's tangent assembly 3-8x
(measured: docs/speed.md). One thread also makes the results independent of the number of cores
(a threaded product sums in another order). threadpoolctl does this too; it is not a dependency
of the package, so the thread-count functions are found directly.
"""
from __future__ import annotations

import ctypes
from contextlib import contextmanager

# The OpenBLAS thread-count functions, unprefixed and as numpy's and scipy's wheels name them
# (each wheel brings an OpenBLAS of its own, its symbols prefixed), (set, get) pairs.
_OPENBLAS_THREAD_FUNCTIONS = (("openblas_set_num_threads", "openblas_get_num_threads"),
                              ("scipy_openblas_set_num_threads", "scipy_openblas_get_num_threads"),
                              ("scipy_openblas_set_num_threads64_", "scipy_openblas_get_num_threads64_"),
                              ("openblas_set_num_threads64_", "openblas_get_num_threads64_"))
_openblas_controls: list | None = None


def openblas_controls() -> list:
    """The (set, get) thread-count functions of every OpenBLAS loaded in this process (numpy's and
    scipy's: two libraries in the wheels), found through /proc/self/maps; [] where there is none
    or it cannot be found (another BLAS, another system): then nothing is ever limited. Looked up
    once (numpy and scipy.linalg, imported by the callers, have loaded theirs by then)."""
    global _openblas_controls
    if _openblas_controls is None:
        try:
            with open("/proc/self/maps") as maps:
                paths = sorted({line.split()[-1] for line in maps if "openblas" in line.rsplit("/", 1)[-1].lower()})
        except OSError:
            paths = []
        found = []
        for path in paths:
            try:
                lib = ctypes.CDLL(path)  # already loaded: the same handle, nothing is loaded again
            except OSError:
                continue
            for set_name, get_name in _OPENBLAS_THREAD_FUNCTIONS:
                if hasattr(lib, set_name) and hasattr(lib, get_name):
                    found.append((getattr(lib, set_name), getattr(lib, get_name)))
                    break
        _openblas_controls = found
    return _openblas_controls


@contextmanager
def one_blas_thread():
    """Run the block on one OpenBLAS thread, the previous thread counts restored after it.

    The coupling's dense algebra is small (an LU and matrix-vector products of a few hundred
    unknowns, a least-squares problem of a few columns): a second thread saves little on an idle
    machine, and when other work keeps the other core busy OpenBLAS's threads wait for each other
    at every call, which made the LU of the model Jacobian tens of times slower (measured:
    docs/speed.md). One thread also makes these results independent of the number of cores (a
    threaded LU sums in another order). Nothing changes where no OpenBLAS is found."""
    controls = openblas_controls()
    previous = [int(get()) for _, get in controls]
    for (set_threads, _), n in zip(controls, previous):
        if n > 1:
            set_threads(1)
    try:
        yield
    finally:
        for (set_threads, _), n in zip(controls, previous):
            if n > 1:
                set_threads(n)
