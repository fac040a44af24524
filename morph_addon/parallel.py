# SPDX-License-Identifier: GPL-3.0-or-later
"""Splitting an array computation over a few threads (numpy releases the GIL in its loops).

``run_chunks(fn, n, min_chunk)`` splits ``range(n)`` into contiguous slices, one per thread
(none shorter than ``min_chunk``), calls ``fn(slice)`` for each and returns the results in
order. The threads live in one persistent pool (started on first use). The thread count is
``os.cpu_count()`` capped to 2..4, or the environment variable ``MORPH_THREADS`` (read at
every call; ``1`` means a plain call ``[fn(slice(0, n))]`` in the calling thread). Blender's
own modifiers use every core; numpy uses one unless the work is split like this.

An exception raised by ``fn`` in any slice is raised again in the caller (the first one, in
slice order) after every slice has finished.
"""

import os
import threading
from concurrent.futures import ThreadPoolExecutor

__all__ = ["run_chunks", "thread_count", "threads_for", "WORKERS"]

MAX_THREADS = 4

_pool = None
_pool_size = 0
_lock = threading.Lock()
_local = threading.local()


# (read once: os.cpu_count() reads the system's list of processors at every call, up to
# tens of microseconds inside Blender, and run_chunks asks at every call)
_CPUS = os.cpu_count() or 1


def thread_count():
    """Threads ``run_chunks`` uses: ``MORPH_THREADS`` if set to a positive integer, else
    ``os.cpu_count()`` (at import) clamped to 2..4 (1 on a one-core machine)."""
    env = os.environ.get("MORPH_THREADS", "").strip()
    if env:
        try:
            return max(1, int(env))
        except ValueError:
            pass
    return 1 if _CPUS < 2 else min(_CPUS, MAX_THREADS)


#: the thread count at import (``thread_count()`` reads MORPH_THREADS at every call)
WORKERS = thread_count()


def _executor(size):
    global _pool, _pool_size
    with _lock:
        if _pool is None or _pool_size < size:
            old = _pool
            _pool = ThreadPoolExecutor(max_workers=size, thread_name_prefix="morph")
            _pool_size = size
            if old is not None:
                old.shutdown(wait=False)
        return _pool


def slices(n, parts, min_chunk=1):
    """``range(n)`` as at most ``parts`` contiguous slices of near-equal length, none shorter
    than ``min_chunk`` (fewer slices when ``n`` is small)."""
    n = int(n)
    parts = max(1, min(int(parts), n // max(1, int(min_chunk)) or 1))
    bounds = [n * i // parts for i in range(parts + 1)]
    return [slice(bounds[i], bounds[i + 1]) for i in range(parts)]


def threads_for(workers=None):
    """The threads :func:`run_chunks` would use with ``workers`` for a large enough input:
    ``workers`` (default: ``thread_count()``), 1 inside one of the pool's threads (a nested
    call runs plainly: the pool may be busy with it)."""
    if getattr(_local, "worker", False):
        return 1
    return thread_count() if workers is None else max(1, int(workers))


def run_chunks(fn, n, min_chunk=65536, workers=None):
    """``[fn(s) for s in slices]`` with the slices of ``range(n)`` run on the pool's threads
    (the calling thread takes the first). ``workers``: at most that many threads (default:
    ``thread_count()``). See the module docstring."""
    threads = threads_for(workers)
    if threads <= 1 or n < 2 * max(1, min_chunk):
        return [fn(slice(0, n))]
    parts = slices(n, threads, min_chunk)
    if len(parts) == 1:
        return [fn(parts[0])]
    pool = _executor(len(parts) - 1)
    futures = [pool.submit(_in_worker, fn, s) for s in parts[1:]]
    first = error = None
    try:
        first = fn(parts[0])
    except BaseException as exc:  # noqa: BLE001 - re-raised after the workers finished
        error = exc
    results = [first]
    for future in futures:
        try:
            results.append(future.result())
        except BaseException as exc:  # noqa: BLE001
            if error is None:
                error = exc
    if error is not None:
        raise error
    return results


def _in_worker(fn, s):
    _local.worker = True
    return fn(s)
