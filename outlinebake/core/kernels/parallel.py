"""Serial and parallel variants of the geometry kernels, and their scratch arrays.

The hot kernels exist twice: compiled serially and with ``parallel=True``
(``numba.prange`` over independent items: points, triangles, blocks, pairs). Each
output element is written by one iteration, or is a minimum under a total order,
an integer count or a logical or, so both variants give the same bytes whatever
the thread count. The parallel variants run only where numba's thread pool is
safe (:func:`parallel_ok`): in the main thread of the process that imported this
module, outside multiprocessing children and bake's pool workers (fork after the
pool started can hang a child; the workqueue layer must not be entered from two
threads at once). ``NUMBA_NUM_THREADS=1`` turns them off too.

:func:`dispatch` and :func:`both` make the function that picks a variant per call;
:func:`chunk`, :func:`deal` and :func:`group` are the loop helpers the parallel
variants share.
"""

from __future__ import annotations

import multiprocessing
import os
import threading
import types
from typing import Any, Protocol, cast

import numba
import numpy as np

from .._jit import njit, readonly

#: set by :func:`serial_only` (bake's pool workers): never the parallel variants
_SERIAL = False


#: the process this module was imported in (a forked child has another pid)
_PID = os.getpid()


#: tests force one variant: None (decide), True (parallel where safe), False (serial)
_FORCE: bool | None = None


class Dispatched(Protocol):
    """A kernel as :func:`dispatch` returns it: callable, with both variants."""

    serial: Any
    parallel: Any

    def __call__(self, *args: Any) -> Any: ...


def serial_only() -> None:
    """Use only the serial variants in this process (bake's pool worker start-up)."""
    global _SERIAL
    _SERIAL = True


def parallel_ok() -> bool:
    """Whether the parallel variants may run here (see the comment above)."""
    if _SERIAL or _FORCE is False or numba.config.NUMBA_NUM_THREADS < 2:
        return False
    return (
        os.getpid() == _PID
        and threading.current_thread() is threading.main_thread()
        and multiprocessing.parent_process() is None
    )


_LAYER_CHOSEN = False


def _choose_layer() -> None:
    """Before numba's first parallel launch: its ``workqueue`` threading layer, unless
    ``NUMBA_THREADING_LAYER`` says otherwise. It is fork-safe (bake forks its pool
    workers; GNU OpenMP's pool is not), and is only entered from the main thread here;
    its threads sleep between kernels instead of spinning on the shared cores."""
    global _LAYER_CHOSEN
    if _LAYER_CHOSEN:
        return
    _LAYER_CHOSEN = True
    from numba.np.ufunc import parallel

    if "NUMBA_THREADING_LAYER" not in os.environ and not getattr(parallel, "_is_initialized", True):
        numba.config.THREADING_LAYER = "workqueue"


def _twin(fn, suffix):
    """A copy of ``fn`` under another name (numba caches per qualified name)."""
    g = types.FunctionType(
        fn.__code__, fn.__globals__, fn.__name__ + suffix, fn.__defaults__, fn.__closure__
    )
    g.__qualname__ = fn.__qualname__ + suffix
    g.__doc__ = fn.__doc__
    return g


#: work below which a kernel runs serially anyway (waking the threads costs a few
#: microseconds, and milliseconds when other processes keep the cores busy):
#: items of the cheap per-item kernels, pairs of the pair kernels
_MIN_ITEMS = 1 << 18


_MIN_PAIRS = 1 << 15


#: scratch arrays of the parallel variants, reused from call to call (first touch of
#: fresh memory is what costs on some machines; numba's allocator also gets no huge
#: pages): only the main thread uses them (``parallel_ok``)
_BUFFERS: dict = {}


def scratch(key: str, n: int, dtype=np.int64) -> np.ndarray:
    """A reusable scratch array of ``n`` elements (contents undefined)."""
    buf = _BUFFERS.get(key)
    if buf is None or buf.size < n or buf.dtype != dtype:
        old = 0 if buf is None else buf.size
        buf = _BUFFERS[key] = np.empty(max(n, old + old // 4), dtype)
    return buf[:n]


def release_scratch() -> None:
    """Free the scratch arrays (:func:`~outlinebake.core.outline.outline_shell` does at
    the end)."""
    _BUFFERS.clear()


def dispatch(serial, parallel, name, doc, size, threads=False, extra=None, ro=()):
    """``serial(*args)`` or ``parallel(*args)``: parallel where :func:`parallel_ok` and
    the work (``size(args)``) is large enough. With ``threads``, ``parallel(*args,
    numba.get_num_threads())`` (called inside a kernel it would keep it out of the
    cache); ``extra(args, parallel)``: more arguments (scratch arrays) for either;
    ``ro``: positions of input arrays, passed read-only (one compiled signature
    whether the caller's arrays are writable or not: :func:`._jit.inputs`)."""

    def run(*args):
        if ro:
            args = tuple(readonly(a) if i in ro else a for i, a in enumerate(args))
        par = size(args) >= (_MIN_PAIRS if threads else _MIN_ITEMS) and parallel_ok()
        if par:
            _choose_layer()  # before anything starts numba's threads
        more = extra(args, par) if extra is not None else ()
        if not par:
            return serial(*args, *more)
        if threads:
            return parallel(*args, *more, numba.get_num_threads())
        return parallel(*args, *more)

    run.__name__ = run.__qualname__ = name
    run.__doc__ = doc
    kernel = cast(Dispatched, run)
    kernel.serial = serial
    kernel.parallel = parallel
    return kernel


def both(size, inputs=()):
    """Decorator: the kernel compiled serially and in parallel (its ``prange`` loops
    threaded); the returned function picks one per call (``dispatch``). ``inputs``:
    names of the input arrays (passed read-only)."""

    def wrap(fn):
        params = fn.__code__.co_varnames[: fn.__code__.co_argcount]
        return dispatch(
            njit(fn),
            njit(parallel=True)(_twin(fn, "_par")),
            fn.__name__,
            fn.__doc__,
            size,
            ro=tuple(params.index(n) for n in inputs),
        )

    return wrap


def rows_of(i, axis=0):
    """Work size: ``args[i].shape[axis]``."""
    return lambda args: args[i].shape[axis]


#: chunks per thread of the chunked parallel loops (balance: chunks are dealt out
#: round-robin to the threads)
CHUNKS_PER_THREAD = 64


@njit
def group(keys, n, start, fill, idx):
    """Stable counting sort of the indices of ``keys`` (values in ``[0, n)``): the
    indices of key ``g`` are ``idx[start[g]:start[g + 1]]``, ascending (``start``
    (n + 1), ``fill`` (n), ``idx`` (len(keys)): scratch)."""
    for g in range(n + 1):
        start[g] = 0
    for i in range(keys.shape[0]):
        start[keys[i] + 1] += 1
    for g in range(n):
        start[g + 1] += start[g]
        fill[g] = start[g]
    for i in range(keys.shape[0]):
        g = keys[i]
        idx[fill[g]] = i
        fill[g] += 1


def group_scratch(nkeys, ngroups):
    return (scratch("gstart", ngroups + 1), scratch("gfill", ngroups), scratch("gidx", nkeys))


@njit
def deal(j, per, nthreads):
    """Chunk of parallel iteration ``j`` (``per`` per thread): numba gives each thread
    a contiguous run of iterations, so chunks are dealt round-robin for balance."""
    return (j % per) * nthreads + j // per


@njit
def chunk(j, nchunks, n):
    """Rows ``[r0, r1)`` of chunk ``j`` of ``nchunks`` over ``n`` rows."""
    return j * n // nchunks, (j + 1) * n // nchunks
