# SPDX-License-Identifier: GPL-3.0-or-later
"""A small persistent pool of worker threads for numpy work split into contiguous chunks.

numpy releases the GIL inside its vectorised loops and BLAS calls, so independent slices of a
large array operation can run on several cores at once. :func:`run_chunks` splits
``range(n)`` into contiguous slices, runs ``fn(slice)`` for each (one in the calling thread,
the others on the pool) and returns the results in slice order. Pure Python and numpy; no
state besides the lazily created pool.
"""

import os
import threading
from concurrent.futures import ThreadPoolExecutor

__all__ = ["WORKERS", "run_chunks"]

WORKERS = max(1, min(os.cpu_count() or 1, 8))
"""Default number of slices run at once (the number of cores, at most 8)."""

_pool = None
_pool_lock = threading.Lock()
_local = threading.local()


def _executor():
    global _pool
    with _pool_lock:
        if _pool is None:
            _pool = ThreadPoolExecutor(max_workers=max(1, WORKERS - 1),
                                       thread_name_prefix="morph-chunks",
                                       initializer=_mark_worker)
        return _pool


def _mark_worker():
    _local.worker = True


def slices(n, parts):
    """``parts`` contiguous slices covering ``range(n)`` with sizes differing by at most 1."""
    parts = max(1, min(int(parts), int(n))) if n > 0 else 1
    bounds = [(n * i) // parts for i in range(parts + 1)]
    return [slice(bounds[i], bounds[i + 1]) for i in range(parts)]


def run_chunks(fn, n, min_chunk, workers=None):
    """``[fn(sl) for sl in slices]`` over contiguous slices of ``range(n)``, run concurrently.

    ``range(n)`` is cut into ``k = min(workers, n // min_chunk)`` slices (at least one, so
    every slice has at least ``min_chunk`` items unless ``n < min_chunk``); ``workers``
    defaults to :data:`WORKERS`. With one slice ``fn`` runs directly in the calling thread.
    Otherwise the first ``k - 1`` slices go to the persistent pool and the last one runs in
    the calling thread. Results come back in slice order. When slices raise, one exception
    is re-raised (the calling thread's, else the earliest slice's) after every slice has
    finished. Calls made from inside a pool thread run serially (no nested waiting on the
    pool).
    """
    n = int(n)
    k = WORKERS if workers is None else max(1, int(workers))
    k = min(k, max(1, n // max(1, int(min_chunk))))
    if k <= 1 or getattr(_local, "worker", False):
        return [fn(slice(0, n))]
    parts = slices(n, k)
    pool = _executor()
    futures = [pool.submit(fn, sl) for sl in parts[:-1]]
    error = None
    try:
        last = fn(parts[-1])
    except BaseException as exc:         # re-raised once the pool's slices are done
        error, last = exc, None
    results = []
    for fut in futures:
        try:
            results.append(fut.result())
        except BaseException as exc:
            error = error or exc
            results.append(None)
    if error is not None:
        raise error
    results.append(last)
    return results
