# SPDX-License-Identifier: GPL-3.0-or-later
"""Benchmark of polyline binding and deformation (techniques §3), plain Python + numpy.

Run with ``.venv/bpy-5.3.0/bin/python bench/polyline_bind.py`` (``--sizes 262144,1048576``,
``--polyline 10000``, ``--quick`` for a small check). For each vertex count N (a square
grid over [-1, 1]^2) and polyline point count M (a wavy curve crossing the grid, and a
spiral), it prints:

* ``bind`` wall and CPU seconds and peak memory (tracemalloc, numpy's allocations) of
  ``polyline.bind``, and its work estimate ``polyline.bind_cost``;
* the exhaustive binding used before (every point against every segment), timed on all
  points where that takes at most ``--reference-pairs`` point-segment pairs, otherwise on
  a subset and scaled linearly (it is linear in N; marked "est.");
* ``deform`` per frame: median ms over a few calls, ns per vertex, next to the previous
  formula.

``polyline_rows(sizes)`` returns the same figures as a list of dicts for the lead's
benchmark. The machine is shared: the CPU time is the steadier figure.
"""

import argparse
import math
import os
import statistics
import sys
import time
import tracemalloc

import numpy as np

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if REPO not in sys.path:
    sys.path.insert(0, REPO)

from morph_addon import polyline  # noqa: E402


def _grid(n):
    side = max(2, int(round(math.sqrt(n))))
    g = np.linspace(-1.0, 1.0, side)
    return np.stack(np.meshgrid(g, g), -1).reshape(-1, 2)


def _curve(kind, m):
    if kind == "wave":
        x = np.linspace(-0.95, 0.95, m)
        return np.stack((x, 0.5 * np.sin(6.0 * x)), 1)
    th = np.linspace(0.0, 2.0 * math.pi * 10.0, m)         # "spiral": 10 turns
    return np.stack((th * np.cos(th), th * np.sin(th)), 1) / (2.0 * math.pi * 10.0) * 0.95


def _exhaustive(points, line):
    """The binding before the index: every point against every segment."""
    fr = polyline._Frames(np.asarray(line, dtype=np.float64), "reference")
    p = np.asarray(points, dtype=np.float64)
    with np.errstate(over="ignore", invalid="ignore"):
        return polyline._bind_exhaustive(p, fr)


def _old_deform(binding, line):
    fr = polyline._Frames(np.asarray(line, dtype=np.float64), "reference")
    k, d, r = binding.segment, binding.d, binding.r
    length = fr.L[k]
    s_a = fr.cA[k] * d
    s_b = length + fr.cB[k] * d
    s = np.where(r < 0.0, s_a + r * length,
                 np.where(r > 1.0, s_b + (r - 1.0) * length, (1.0 - r) * s_a + r * s_b))
    t = fr.t[k]
    normal = np.stack((-t[:, 1], t[:, 0]), axis=1)
    return fr.A[k] + d[:, None] * normal + s[:, None] * t


def _timed(call):
    wall, cpu = time.perf_counter(), time.process_time()
    out = call()
    return out, time.perf_counter() - wall, time.process_time() - cpu


def _median_ms(call, repeat):
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        call()
        times.append(time.perf_counter() - start)
    return 1000.0 * statistics.median(times)


def polyline_rows(sizes=(262_144, 1_048_576), polylines=(10_000,), kinds=("wave", "spiral"),
                  reference_pairs=2e7, deform_repeat=5, memory=True):
    """Bind and deform figures per (vertex count, polyline point count, curve): a list of
    dicts with keys ``case``, ``vertices``, ``polyline_points``, ``bind_s``, ``bind_cpu_s``,
    ``bind_peak_mb`` (None when ``memory`` is false), ``work``, ``reference_s``,
    ``reference_estimated``, ``speedup``, ``same`` (the index's binding equals the
    exhaustive one on the points the reference ran on), ``deform_ms``,
    ``deform_ns_per_vertex``, ``old_deform_ms``."""
    rows = []
    for n in sizes:
        pts = _grid(n)
        for m in polylines:
            for kind in kinds:
                line = _curve(kind, m)
                k = m - 1
                binding, wall, cpu = _timed(lambda: polyline.bind(pts, line))
                peak = None
                if memory:
                    tracemalloc.start()
                    polyline.bind(pts, line)
                    peak = tracemalloc.get_traced_memory()[1] / 2 ** 20
                    tracemalloc.stop()
                # The exhaustive reference, on a subset when all of it would take too long.
                count = int(min(pts.shape[0], max(1, reference_pairs // k)))
                sub = np.random.default_rng(0).choice(pts.shape[0], count, replace=False)
                sub.sort()
                ref, ref_wall, _ = _timed(lambda: _exhaustive(pts[sub], line))
                same = bool(np.array_equal(ref[0], binding.segment[sub])
                            and np.array_equal(ref[1], binding.d[sub])
                            and np.array_equal(ref[2], binding.r[sub]))
                ref_s = ref_wall * pts.shape[0] / count
                moved = line + 0.05 * np.stack((np.sin(7 * line[:, 1]), np.cos(5 * line[:, 0])), 1)
                deform_ms = _median_ms(lambda: polyline.deform(binding, moved), deform_repeat)
                old_ms = _median_ms(lambda: _old_deform(binding, moved), deform_repeat)
                rows.append({
                    "case": f"polyline bind, {kind} curve",
                    "vertices": int(pts.shape[0]),
                    "polyline_points": int(m),
                    "bind_s": wall,
                    "bind_cpu_s": cpu,
                    "bind_peak_mb": peak,
                    "work": polyline.bind_cost(pts.shape[0], m)[0],
                    "reference_s": ref_s,
                    "reference_estimated": count < pts.shape[0],
                    "speedup": ref_s / wall,
                    "same": same,
                    "deform_ms": deform_ms,
                    "deform_ns_per_vertex": 1e6 * deform_ms / pts.shape[0],
                    "old_deform_ms": old_ms,
                })
    return rows


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", default="262144,1048576")
    parser.add_argument("--polyline", default="10000")
    parser.add_argument("--kinds", default="wave,spiral")
    parser.add_argument("--reference-pairs", type=float, default=2e7)
    parser.add_argument("--no-memory", action="store_true")
    parser.add_argument("--quick", action="store_true", help="16k vertices, 1000 points")
    args = parser.parse_args(argv)
    sizes = [16_384] if args.quick else [int(s) for s in args.sizes.split(",")]
    lines = [1000] if args.quick else [int(s) for s in args.polyline.split(",")]
    try:
        load = "load average %.1f %.1f %.1f" % os.getloadavg()
    except OSError:
        load = ""
    print(f"polyline bind / deform, numpy {np.__version__}, {os.cpu_count()} CPUs, {load}")
    print(f"{'case':28s} {'N':>9s} {'M':>6s} {'bind s':>7s} {'cpu s':>6s} {'peak MB':>8s} "
          f"{'before s':>10s} {'speedup':>8s} {'same':>5s} {'deform ms':>9s} {'ns/v':>5s} "
          f"{'before ms':>9s}")
    for row in polyline_rows(sizes, lines, args.kinds.split(","), args.reference_pairs,
                             memory=not args.no_memory):
        peak = "-" if row["bind_peak_mb"] is None else f"{row['bind_peak_mb']:.0f}"
        before = f"{row['reference_s']:.1f}" + (" est." if row["reference_estimated"] else "")
        print(f"{row['case']:28s} {row['vertices']:9d} {row['polyline_points']:6d} "
              f"{row['bind_s']:7.2f} {row['bind_cpu_s']:6.2f} {peak:>8s} {before:>10s} "
              f"{row['speedup']:8.0f} {str(row['same']):>5s} {row['deform_ms']:9.1f} "
              f"{row['deform_ns_per_vertex']:5.0f} {row['old_deform_ms']:9.1f}")


if __name__ == "__main__":
    main()
