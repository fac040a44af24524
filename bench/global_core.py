# SPDX-License-Identifier: GPL-3.0-or-later
"""Benchmark of the global deformations of the core (numpy only, no Blender).

Run with any Python that has numpy, from the repository root::

    python bench/global_core.py [--vertices 262144] [--threads 1,2]

For a stood-up grid (each row of vertices shares its height: the trigonometry runs once per
row) and for scattered points (once per point), it prints the milliseconds of ``taper``,
``twist`` and ``bend`` called as functions and through a ``global_deform.Binding`` made
once, per thread count forced through ``MORPH_THREADS`` (the median of the runs, thread
counts alternating).
"""

import argparse
import os
import statistics
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from morph_addon import global_deform as gd  # noqa: E402


def meshes(vertices):
    side = int(round(vertices ** 0.5))
    x, h = np.meshgrid(np.linspace(-1.0, 1.0, side), np.linspace(-1.0, 1.0, side))
    grid = np.stack([x.ravel(), np.zeros(side * side), h.ravel()], 1).astype(np.float32)
    scattered = np.random.default_rng(0).uniform(-1.0, 1.0, (vertices, 3)).astype(np.float32)
    return {"grid": grid, "scattered": scattered}


def rows(vertices=262144, threads=(1, 2), repeat=15):
    """``(mesh, way, deformation, threads, ms)`` tuples."""
    out = {}
    old = os.environ.get("MORPH_THREADS")
    try:
        for mesh, p in meshes(vertices).items():
            binding = gd.Binding(p, 2)
            calls = {
                ("function", "taper"): lambda: gd.taper(p, 2, 1.0, 0.5),
                ("function", "twist"): lambda: gd.twist(p, 1.3),
                ("function", "bend"): lambda: gd.bend(p, 0.8),
                ("binding", "taper"): lambda: binding.taper(1.0, 0.5),
                ("binding", "twist"): lambda: binding.twist(1.3),
                ("binding", "bend"): lambda: binding.bend(0.8),
            }
            for _ in range(repeat):
                for th in threads:
                    os.environ["MORPH_THREADS"] = str(th)
                    for (way, name), call in calls.items():
                        t0 = time.perf_counter()
                        call()
                        out.setdefault((mesh, way, name, th), []).append(time.perf_counter() - t0)
    finally:
        if old is None:
            os.environ.pop("MORPH_THREADS", None)
        else:
            os.environ["MORPH_THREADS"] = old
    return [(*key, statistics.median(t) * 1e3) for key, t in out.items()]


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--vertices", type=int, default=262144)
    parser.add_argument("--threads", default="1,2")
    args = parser.parse_args(argv)
    threads = [int(t) for t in args.threads.split(",") if t]
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"numpy {np.__version__}, {os.cpu_count()} cores, load average {load:.1f}")
    for mesh, way, name, th, ms in rows(args.vertices, threads):
        print(f"{mesh:<10} {way:<9} {name:<6} threads {th}  {ms:7.2f} ms", flush=True)


if __name__ == "__main__":
    main()
