# SPDX-License-Identifier: GPL-3.0-or-later
"""Budgets against measurements (issue 12), for ``python dev.py load``: the memory an FFD
binding of a 17x17x17 lattice to 1M vertices takes against the estimate Morph refuses by
(``ffd.binding_bytes``, ``operators.budget``), and the polyline binding time for 1M vertices
and a 10,000-point polyline. Plain numpy (the core); runs inside Blender's Python too."""

import os
import sys
import time
import tracemalloc

import numpy as np

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if REPO not in sys.path:
    sys.path.insert(0, REPO)

from morph_addon import ffd, polyline  # noqa: E402


def ffd_memory(vertices=1_000_000, points_per_axis=17, seed=0):
    """Estimate and measured peak (tracemalloc: numpy's allocations) of binding."""
    rng = np.random.default_rng(seed)
    co = rng.uniform(-1.0, 1.0, (vertices, 3)).astype(np.float32)
    degrees = (points_per_axis - 1,) * 3
    estimate = ffd.binding_bytes(vertices, degrees)
    tracemalloc.start()
    start = time.perf_counter()
    binding = ffd.FFD(co, (-1.0, -1.0, -1.0), (2.0, 0, 0), (0, 2.0, 0), (0, 0, 2.0), degrees)
    seconds = time.perf_counter() - start
    _current, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    kept = getattr(binding, "nbytes", None)
    del binding
    return {"vertices": vertices, "lattice": points_per_axis, "estimate": estimate,
            "peak": peak, "kept": kept, "seconds": seconds, "holds": peak <= estimate}


def polyline_bind_time(vertices=1_000_000, points=10_000, seed=0):
    """Seconds to bind ``vertices`` points of a strip to a wavy ``points``-point polyline."""
    rng = np.random.default_rng(seed)
    x = np.linspace(0.0, 100.0, points)
    line = np.stack((x, np.sin(x * 0.7) * 2.0), axis=1)
    xy = np.stack((rng.uniform(0.0, 100.0, vertices), rng.uniform(-6.0, 6.0, vertices)), axis=1)
    start = time.perf_counter()
    binding = polyline.bind(xy, line)
    seconds = time.perf_counter() - start
    check = polyline.deform(binding, line)
    return {"vertices": vertices, "points": points, "seconds": seconds,
            "exact_at_rest": float(np.abs(check - xy).max()), "target_s": 10.0}


def print_rows(ffd_row, poly_row, bake=None):
    mb = 1024.0 * 1024.0
    print("\nBudgets against measurements")
    print("| what | estimate | measured | within |")
    print("| --- | ---: | ---: | --- |")
    print(f"| FFD binding, {ffd_row['lattice']}^3 lattice, {ffd_row['vertices']:,} vertices "
          f"(peak while binding, {ffd_row['seconds']:.1f} s) | {ffd_row['estimate'] / mb:.0f} MB "
          f"| {ffd_row['peak'] / mb:.0f} MB | {'yes' if ffd_row['holds'] else 'NO'} |")
    if bake is not None:
        print(f"| bake, {bake['frames']} frames x {bake['vertices']:,} vertices (peak growth) "
              f"| {bake['estimate'] / mb:.0f} MB | {bake['growth'] / mb:.0f} MB | "
              f"{'yes' if bake['growth'] <= bake['estimate'] else 'NO'} |")
    print(f"| polyline bind, {poly_row['vertices']:,} vertices x {poly_row['points']:,} points "
          f"| target {poly_row['target_s']:.0f} s | {poly_row['seconds']:.1f} s | "
          f"{'yes' if poly_row['seconds'] <= poly_row['target_s'] else 'NO'} |")


if __name__ == "__main__":
    print_rows(ffd_memory(), polyline_bind_time())
