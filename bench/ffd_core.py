# SPDX-License-Identifier: GPL-3.0-or-later
"""Benchmark of the FFD core (numpy only, no Blender): the per-frame deform of a binding.

Run with any Python that has numpy, from the repository root::

    python bench/ffd_core.py [--vertices 262144,1048576] [--lattices 4,8,17] [--threads 1,2]

For each vertex count and lattice of ``r x r x r`` control points (all points inside and
moving, float32 input points and tables) it prints the milliseconds per
``FFD.deform``, the multiply-adds per second of the algorithm (counted by
``morph_addon.ffd._kernel.multiply_adds``: the outer product of two axes' tables, one matrix
product with the displacement of the control points, the third axis per point), the
multiply-adds per second of ONE numpy float32 matrix product of the same size (all the points'
outer products times the displacement matrix, ``(N, K) @ (K, 3 r)`` with ``K = r^2``), their
ratio, and the binding's bytes per vertex. Each figure is the best of several runs, deform
and reference alternating (the machine may be shared: the load average is printed, and on
a busy machine wall-clock times of long runs include the time other processes ran).
:func:`ffd_rows` returns the rows as dicts for other scripts.
"""

import argparse
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from morph_addon import ffd  # noqa: E402
from morph_addon.ffd import _kernel  # noqa: E402

BOX = ((0.0, 0.0, 0.0), (1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))


def _best(fn, repeat):
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def ffd_rows(sizes=((262144, 4), (262144, 8), (262144, 17), (1048576, 4), (1048576, 8),
                    (1048576, 17)), threads=(None,), repeat=5, seed=0):
    """One dict per ``(n_vertices, points_per_axis)`` in ``sizes`` and thread count.

    Keys: ``vertices``, ``lattice`` (points per axis), ``threads`` (None: the default),
    ``deform_ms``, ``macs`` (multiply-adds per deform), ``gmacs`` (10^9 multiply-adds per
    second of the deform), ``gemm_gmacs`` (of one numpy GEMM of the same size),
    ``ratio`` (``gmacs / gemm_gmacs``), ``bind_ms``, ``bytes_per_vertex`` (``FFD.nbytes``
    per vertex) and ``estimate_bytes_per_vertex`` (``ffd.binding_bytes`` per vertex).
    """
    rng = np.random.default_rng(seed)
    rows = []
    for n, r in sizes:
        degrees = (r - 1,) * 3
        pts = rng.random((n, 3)).astype(np.float32)
        t0 = time.perf_counter()
        binding = ffd.FFD(pts, *BOX, degrees)
        bind = time.perf_counter() - t0
        cp = binding.rest_control_points + rng.normal(0.0, 0.05, (r, r, r, 3))
        macs = _kernel.multiply_adds(n, degrees)
        a, b, f = _kernel.plan(degrees)
        k = (degrees[a] + 1) * (degrees[b] + 1)
        lhs = rng.random((n, k), dtype=np.float32)
        rhs = rng.random((k, 3 * (degrees[f] + 1)), dtype=np.float32)
        gemm_out = np.empty((n, rhs.shape[1]), dtype=np.float32)
        for th in threads:
            binding._deform(cp, threads=th)              # warm-up
            t_def, t_gemm = float("inf"), float("inf")
            for _ in range(repeat):                       # alternate: same machine state
                t_def = min(t_def, _best(lambda: binding._deform(cp, threads=th), 1))
                t_gemm = min(t_gemm, _best(lambda: np.matmul(lhs, rhs, out=gemm_out), 1))
            gmacs = macs / t_def / 1e9
            gemm = n * k * rhs.shape[1] / t_gemm / 1e9
            rows.append({
                "vertices": n, "lattice": r, "threads": th,
                "deform_ms": t_def * 1e3, "macs": macs, "gmacs": gmacs,
                "gemm_gmacs": gemm, "ratio": gmacs / gemm, "bind_ms": bind * 1e3,
                "bytes_per_vertex": binding.nbytes / n,
                "estimate_bytes_per_vertex": ffd.binding_bytes(n, degrees, np.float32,
                                                               np.float32) / n,
            })
        del binding, lhs, gemm_out
    return rows


def _ints(text):
    return [int(x) for x in text.split(",") if x]


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--vertices", default="262144,1048576")
    parser.add_argument("--lattices", default="4,8,17")
    parser.add_argument("--threads", default="",
                        help="comma-separated thread counts to compare (default: automatic)")
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args(argv)
    sizes = [(n, r) for n in _ints(args.vertices) for r in _ints(args.lattices)]
    threads = _ints(args.threads) or [None]
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"numpy {np.__version__}, {os.cpu_count()} cores, load average {load:.1f}")
    print(f"{'vertices':>9} {'lattice':>8} {'threads':>7} {'deform ms':>10} {'GMAC/s':>7} "
          f"{'GEMM GMAC/s':>11} {'ratio':>6} {'bind ms':>8} {'B/vertex':>8} {'estimate':>8}")
    for row in ffd_rows(sizes, threads, args.repeat):
        lat = f"{row['lattice']}^3"
        th = "auto" if row["threads"] is None else str(row["threads"])
        print(f"{row['vertices']:>9} {lat:>8} {th:>7} {row['deform_ms']:>10.1f} "
              f"{row['gmacs']:>7.2f} {row['gemm_gmacs']:>11.2f} {row['ratio']:>6.2f} "
              f"{row['bind_ms']:>8.0f} {row['bytes_per_vertex']:>8.1f} "
              f"{row['estimate_bytes_per_vertex']:>8.1f}", flush=True)


if __name__ == "__main__":
    main()
