# SPDX-License-Identifier: GPL-3.0-or-later
"""Benchmark of the FFD core (numpy only, no Blender): the per-frame deform of a binding.

Run with any Python that has numpy, from the repository root::

    python bench/ffd_core.py [--vertices 262144,1048576] [--lattices 4,8,17] [--threads 1,2]
    python bench/ffd_core.py --sparse [--stream] [--vertices 262144] [--lattices 4,8] [--layers 2]
    python bench/ffd_core.py --stream [--vertices 262144] [--threads 1,2]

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

With ``--sparse`` it times instead, per lattice, the deform with ``K`` displaced control
points, summed over those alone and by the factored sum over all, for growing ``K``: where
the two cross is where ``_kernel.sparse_pays`` should switch (its choice is printed too;
``--layers L`` draws the points from L layers of the third axis, ``--stream`` times
``ffd.apply`` instead, whose tables are made per frame). With ``--stream`` alone it times
``ffd.apply`` (no binding kept: a lattice moving relative to the object) with one displaced
point and with every point displaced, per thread count (set through
``morph_addon.ffd.binding.STREAM_THREADS``; None by default: one thread for a sparse sum,
the default count for a full one).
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


def sparse_rows(vertices=262144, lattices=(4, 8), repeat=5, seed=0, layers=None,
                stream=False):
    """Per lattice and displaced-point count ``K``: ``(r, K, sparse ms, factored ms, the
    kernel's choice, the band of the third axis summed)`` (the same binding, ``K`` random
    control points displaced; ``layers``: drawn from the first ``layers`` layers of the
    third axis only, as a lattice moved in some of its layers; ``stream``: ``ffd.apply``,
    tables made per frame, instead of a binding's deform)."""
    rng = np.random.default_rng(seed)
    pts = rng.random((vertices, 3)).astype(np.float32)
    chooser = _kernel.sparse_pays
    rows = []
    for r in lattices:
        degrees = (r - 1,) * 3
        binding = ffd.FFD(pts, *BOX, degrees)
        rest = binding.rest_control_points
        f = _kernel.plan(degrees)[2]
        index = np.arange(r ** 3).reshape(r, r, r)
        pool = (index if layers is None else np.take(index, np.arange(layers), axis=f)).ravel()
        order = rng.permutation(pool)
        counts = sorted({1, 2, 4, 6, 8, 12, 16, 24, 32, 48, 64} & set(range(1, pool.size + 1)))
        for k in counts:
            cp = rest.copy().reshape(-1, 3)
            cp[order[:k]] += rng.normal(0.0, 0.05, (k, 3))
            cp = cp.reshape(rest.shape)
            disp = _kernel.Displacement(cp - rest, np.float32, per_frame_tables=stream)
            if stream:
                def call():
                    ffd.apply(pts, *BOX, cp, dtype=np.float32, out_dtype=np.float32)
            else:
                def call():
                    binding._deform(cp, out_dtype=np.float32)
            times = {}
            try:
                for way in (True, False) * repeat:
                    _kernel.sparse_pays = lambda moved, deg, *_, way=way, **_kw: way
                    times[way] = min(times.get(way, float("inf")), _best(call, 1))
            finally:
                _kernel.sparse_pays = chooser
            rows.append((r, k, times[True] * 1e3, times[False] * 1e3, disp.sparse, disp.band))
    return rows


def stream_rows(vertices=262144, threads=(1, 2), repeat=7, seed=0):
    """``(threads, case, ms)`` of ``ffd.apply`` on a 4x4x4 lattice: the median of
    ``repeat`` runs, thread counts alternating."""
    rng = np.random.default_rng(seed)
    pts = rng.random((vertices, 3)).astype(np.float32)
    box = (np.array([-0.1, -0.1, -0.1]), np.array([1.2, 0.0, 0.0]),
           np.array([0.0, 1.2, 0.0]), np.array([0.0, 0.0, 1.2]))
    rest = ffd.lattice_points(*box, 3, 3, 3)
    one = rest.copy()
    one[1, 1, 1] += (0.0, 0.0, 0.3)
    every = rest + rng.normal(0.0, 0.05, rest.shape)
    times = {}
    from morph_addon.ffd import binding
    old = binding.STREAM_THREADS
    try:
        for _ in range(repeat):
            for th in threads:
                binding.STREAM_THREADS = th
                for case, cp in (("one point displaced", one), ("every point", every)):
                    t0 = time.perf_counter()
                    ffd.apply(pts, *box, cp, dtype=np.float32, out_dtype=np.float32)
                    times.setdefault((th, case), []).append(time.perf_counter() - t0)
    finally:
        binding.STREAM_THREADS = old
    return [(th, case, float(np.median(t)) * 1e3) for (th, case), t in times.items()]


def _ints(text):
    return [int(x) for x in text.split(",") if x]


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--vertices", default="262144,1048576")
    parser.add_argument("--lattices", default="4,8,17")
    parser.add_argument("--threads", default="",
                        help="comma-separated thread counts to compare (default: automatic)")
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--sparse", action="store_true",
                        help="time the sparse sum against the factored one (few points moved)")
    parser.add_argument("--layers", type=int, default=None,
                        help="with --sparse: displace points of the first LAYERS layers of "
                             "the third axis only")
    parser.add_argument("--stream", action="store_true",
                        help="time ffd.apply (no binding) per thread count")
    args = parser.parse_args(argv)
    if args.stream and not args.sparse:
        for th, case, ms in stream_rows(_ints(args.vertices)[0], _ints(args.threads) or (1, 2)):
            print(f"threads {th}  {case:<20} {ms:8.2f} ms", flush=True)
        return
    if args.sparse:
        print(f"{'lattice':>8} {'moved':>6} {'sparse ms':>10} {'factored ms':>12} {'chosen':>9}"
              f" {'band':>8}")
        for r, k, sp, fa, choice, band in sparse_rows(_ints(args.vertices)[0],
                                                      _ints(args.lattices), args.repeat,
                                                      layers=args.layers,
                                                      stream=args.stream):
            print(f"{r:>6}^3 {k:>6} {sp:>10.2f} {fa:>12.2f} "
                  f"{'sparse' if choice else 'factored':>9} {str(band):>8}", flush=True)
        return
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
