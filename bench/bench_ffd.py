# SPDX-License-Identifier: GPL-3.0-or-later
"""Benchmark: Morph's FFD next to Blender's Lattice modifier, same mesh, same process.

Run with ``python dev.py bench`` (Blender 5.3 as a module, the extension installed from
the built zip into a throw-away user folder). For each mesh size, a 4x4x4 lattice with
keyframed control points deforms one grid through Morph's FFD and an identical grid
through Blender's own Lattice modifier (B-spline, the same lattice object). Each case
is timed end to end: ``scene.frame_set(f)`` until the evaluated mesh is available, the
median over the measured frames after a warm-up; the two cases alternate, and only
the measured object is visible while it is measured.

Writes ``docs/benchmarks.md`` (a Markdown table with machine, Blender and numpy
information) and ``docs/benchmarks.json``. Absolute times are this machine's; the
ratios are what counts. ``--sizes 16`` (thousands of vertices) runs a tiny check.
"""

import argparse
import json
import os
import platform
import statistics
import sys
import time

import bpy
import numpy as np

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
ADDON = "bl_ext.user_default.morph"


def install():
    if ADDON in bpy.context.preferences.addons:
        return
    zip_path = os.environ.get("MORPH_ZIP")
    if not zip_path:
        sys.exit("bench_ffd.py: set MORPH_ZIP to the built extension zip (python dev.py bench)")
    bpy.ops.extensions.package_install_files(filepath=zip_path, repo="user_default",
                                             enable_on_install=True)


def grid(side, name):
    bpy.ops.mesh.primitive_grid_add(x_subdivisions=side - 1, y_subdivisions=side - 1, size=2.0)
    obj = bpy.context.object
    obj.name = name
    return obj


def animated_lattice(name):
    bpy.ops.object.add(type='LATTICE')
    lat = bpy.context.object
    lat.name = name
    lat.data.points_u = lat.data.points_v = lat.data.points_w = 4
    lat.scale = (2.2, 2.2, 1.0)
    for frame, lift in ((1, 0.0), (30, 0.8)):
        for index in (5, 6, 9, 10, 21, 22, 25, 26):
            point = lat.data.points[index]
            point.co_deform = (point.co[0], point.co[1], point.co[2] + lift)
            lat.data.keyframe_insert(f"points[{index}].co_deform", frame=frame)
    return lat


def time_frames(scene, obj, frames):
    times = []
    for frame in frames:
        start = time.perf_counter()
        scene.frame_set(frame)
        depsgraph = bpy.context.evaluated_depsgraph_get()
        obj.evaluated_get(depsgraph).data.vertices[0].co
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def only_visible(objects, shown):
    for obj in objects:
        obj.hide_viewport = obj is not shown
    bpy.context.view_layer.update()


def measure(side, rounds, frames_per_round):
    bpy.ops.wm.read_homefile(use_empty=True)
    install()
    scene = bpy.context.scene
    lat = animated_lattice("Tool")
    morph = grid(side, "Morph FFD")
    native = grid(side, "Lattice modifier")
    bpy.context.view_layer.objects.active = morph
    bpy.ops.morph.add_deformer(kind='FFD')
    morph.morph.deformers[0].lattice_object = lat
    modifier = native.modifiers.new("Lattice", 'LATTICE')
    modifier.object = lat
    results = {"Morph FFD": [], "Lattice modifier": []}
    frames = list(range(2, 2 + frames_per_round))
    for _ in range(rounds):
        for obj in (morph, native):
            only_visible((morph, native), obj)
            time_frames(scene, obj, frames[:2])  # warm-up
            results[obj.name].append(time_frames(scene, obj, frames))
    status = sys.modules[ADDON + ".operators.live"].status(morph, morph.morph.deformers[0])
    if status:
        raise SystemExit(f"bench: the FFD did not evaluate: {status}")
    return len(morph.data.vertices), {k: statistics.median(v) * 1000.0 for k, v in results.items()}


def machine():
    config = {}
    try:
        info = np.show_config(mode="dicts")
        blas = info.get("Build Dependencies", {}).get("blas", {})
        config["blas"] = f"{blas.get('name', '?')} {blas.get('version', '')}".strip()
    except (TypeError, AttributeError):
        config["blas"] = "unknown"
    return {
        "machine": f"{platform.machine()}, {os.cpu_count()} cores, {platform.system()}",
        "blender": bpy.app.version_string,
        "python": platform.python_version(),
        "numpy": np.__version__,
        **config,
    }


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--sizes", default="16,65,262",
                        help="mesh sizes in thousands of vertices, e.g. 16,65,262,1048")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--frames", type=int, default=7)
    parser.add_argument("--out", default=os.path.join(REPO, "docs"))
    args = parser.parse_args(sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv
                             else sys.argv[1:])
    rows = []
    for size in (int(s) for s in args.sizes.split(",")):
        side = int(round((size * 1024) ** 0.5))
        count, ms = measure(side, args.rounds, args.frames)
        ratio = ms["Morph FFD"] / ms["Lattice modifier"]
        rows.append({"vertices": count, "morph_ms": ms["Morph FFD"],
                     "blender_ms": ms["Lattice modifier"], "ratio": ratio})
        print(f"{count:>9} vertices: Morph FFD {ms['Morph FFD']:8.2f} ms, "
              f"Lattice modifier {ms['Lattice modifier']:8.2f} ms, ratio {ratio:.2f}", flush=True)
    info = machine()
    os.makedirs(args.out, exist_ok=True)
    with open(os.path.join(args.out, "benchmarks.json"), "w") as fh:
        json.dump({"machine": info, "ffd_keyframed_4x4x4": rows}, fh, indent=2)
    lines = [
        "# Benchmarks",
        "",
        "Made by `python dev.py bench`; absolute times are this machine's, the ratio is what counts.",
        "",
        "Machine: " + "; ".join(f"{k} {v}" for k, v in info.items()),
        "",
        "## FFD 4x4x4, keyframed control points, vs Blender's Lattice modifier (B-spline)",
        "",
        "End to end per frame (`frame_set` until the evaluated mesh is available), median.",
        "",
        "| vertices | Morph FFD (ms) | Lattice modifier (ms) | ratio |",
        "| ---: | ---: | ---: | ---: |",
    ]
    lines += [f"| {r['vertices']:,} | {r['morph_ms']:.2f} | {r['blender_ms']:.2f} | {r['ratio']:.2f} |"
              for r in rows]
    with open(os.path.join(args.out, "benchmarks.md"), "w") as fh:
        fh.write("\n".join(lines) + "\n")
    print(f"Wrote {os.path.join(args.out, 'benchmarks.md')}")
    sys.stdout.flush()
    os._exit(0)


if __name__ == "__main__":
    main()
