# SPDX-License-Identifier: GPL-3.0-or-later
"""Benchmark: Morph next to Blender's own C modifiers, same mesh, same process.

Run with ``python dev.py bench`` (Blender 5.3 as a module, the extension installed from
the built zip into a throw-away user folder). For each mesh size and each case, one grid
is deformed by Morph and an identical grid by the native modifiers doing the same work.
Each side is timed end to end: ``scene.frame_set(f)`` until the evaluated mesh is
available, the median over the measured frames after a warm-up; the sides alternate over
several rounds and only the measured object is visible while it is measured.

Writes ``docs/benchmarks.md`` (a Markdown table with machine, Blender and numpy/BLAS
information) and ``docs/benchmarks.json``. Absolute times are this machine's; the ratios
are what counts. ``-- --sizes 16 --rounds 1 --frames 3`` runs a quick check.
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
FRAMES = (1, 60)


def addon(name):
    return sys.modules[f"{ADDON}.{name}"]


def install():
    if ADDON in bpy.context.preferences.addons:
        return
    zip_path = os.environ.get("MORPH_ZIP")
    if not zip_path:
        sys.exit("bench.py: set MORPH_ZIP to the built extension zip (python dev.py bench)")
    bpy.ops.extensions.package_install_files(filepath=zip_path, repo="user_default",
                                             enable_on_install=True)


# -- scene building ----------------------------------------------------------------
def grid(side, name):
    bpy.ops.mesh.primitive_grid_add(x_subdivisions=side - 1, y_subdivisions=side - 1, size=2.0)
    obj = bpy.context.object
    obj.name = name
    return obj


def keyframe(owner, prop, values, index=-1):
    for frame, value in zip(FRAMES, values):
        setattr(owner, prop, value)
        owner.keyframe_insert(prop, frame=frame, index=index)


def morph_deformer(obj, kind, **settings):
    bpy.context.view_layer.objects.active = obj
    bpy.ops.morph.add_deformer(kind=kind)
    d = obj.morph.deformers[obj.morph.active_index]
    for name, value in settings.items():
        setattr(d, name, value)
    return d


def keyframe_deformer(obj, d, prop, values):
    for frame, value in zip(FRAMES, values):
        setattr(d, prop, value)
        obj.keyframe_insert(d.path_from_id(prop), frame=frame)


def lattice(name, animate_points=True):
    bpy.ops.object.add(type='LATTICE')
    lat = bpy.context.object
    lat.name = name
    lat.data.points_u = lat.data.points_v = lat.data.points_w = 4
    lat.scale = (2.2, 2.2, 1.0)
    if animate_points:
        for frame, lift in zip(FRAMES, (0.0, 0.8)):
            for index in (5, 6, 9, 10, 21, 22, 25, 26):
                point = lat.data.points[index]
                point.co_deform = (point.co[0], point.co[1], point.co[2] + lift)
                lat.data.keyframe_insert(f"points[{index}].co_deform", frame=frame)
    return lat


def simple_deform(obj, method, values, prop="angle"):
    mod = obj.modifiers.new(method.title(), 'SIMPLE_DEFORM')
    mod.deform_method = method
    mod.deform_axis = 'Z' if method != 'BEND' else 'Z'
    prop_name = "factor" if method in ('TAPER', 'STRETCH') else "angle"
    for frame, value in zip(FRAMES, values):
        setattr(mod, prop_name, value)
        mod.keyframe_insert(prop_name, frame=frame)
    return mod


# -- cases: each returns (morph object, native object) -------------------------------
def case_ffd_keyframed(side):
    lat = lattice("Tool")
    morph, native = grid(side, "Morph"), grid(side, "Native")
    morph_deformer(morph, 'FFD', lattice_object=lat)
    native.modifiers.new("Lattice", 'LATTICE').object = lat
    return morph, native


def case_ffd_moving(side):
    lat = lattice("Tool", animate_points=False)
    lat.data.points[21].co_deform = (0.0, 0.0, 1.2)
    keyframe(lat, "location", [(-0.5, 0.0, 0.0), (0.5, 0.0, 0.0)])
    morph, native = grid(side, "Morph"), grid(side, "Native")
    morph_deformer(morph, 'FFD', lattice_object=lat)
    native.modifiers.new("Lattice", 'LATTICE').object = lat
    return morph, native


def case_global(kind, method, values, prop):
    def build(side):
        morph, native = grid(side, "Morph"), grid(side, "Native")
        for obj in (morph, native):      # stand the grid up: height to twist/taper/bend
            obj.data.transform(((1, 0, 0, 0), (0, 0, -1, 0), (0, 1, 0, 0), (0, 0, 0, 1)))
        d = morph_deformer(morph, kind)
        keyframe_deformer(morph, d, prop, values)
        simple_deform(native, method, values)
        return morph, native
    return build


def case_warp(side):
    morph, native = grid(side, "Morph"), grid(side, "Native")
    centre = min(range(len(morph.data.vertices)), key=lambda i: morph.data.vertices[i].co.length)
    group = morph.vertex_groups.new(name="seed")
    group.add([centre], 1.0, 'REPLACE')
    d = morph_deformer(morph, 'WARP', seed_group="seed", reach=side // 8, shape=0)
    keyframe_deformer(morph, d, "displacement", [(0, 0, 0), (0, 0, 1)])
    bpy.ops.object.empty_add(location=(0, 0, 0))
    source = bpy.context.object
    bpy.ops.object.empty_add(location=(0, 0, 0))
    target = bpy.context.object
    keyframe(target, "location", [(0, 0, 0), (0, 0, 1)])
    mod = native.modifiers.new("Warp", 'WARP')
    mod.object_from, mod.object_to = source, target
    mod.falloff_radius = 0.25
    return morph, native


def case_stack3(side):
    lat = lattice("Tool")
    morph, native = grid(side, "Morph"), grid(side, "Native")
    d = morph_deformer(morph, 'TWIST')
    keyframe_deformer(morph, d, "twist_factor", [0.0, 2.0])
    morph_deformer(morph, 'FFD', lattice_object=lat)
    morph_deformer(morph, 'TAPER', axis='X', start_scale=1.0, end_scale=0.5)
    simple_deform(native, 'TWIST', [0.0, 2.0])
    native.modifiers.new("Lattice", 'LATTICE').object = lat
    taper = native.modifiers.new("Taper", 'SIMPLE_DEFORM')
    taper.deform_method, taper.factor, taper.deform_axis = 'TAPER', 0.5, 'X'
    return morph, native


def case_idle(side):
    morph, native = grid(side, "Morph"), grid(side, "Native")
    for kind, settings in (('TWIST', {"twist_factor": 0.5}), ('TAPER', {"axis": 'X'}),
                           ('BEND', {"bend_rate": 0.3}), ('MATRIX_FIELD', {}),
                           ('TWIST', {"twist_factor": -0.5})):
        morph_deformer(morph, kind, **settings)
    return morph, native


CASES = (
    ("FFD 4x4x4, keyframed control points", "Lattice modifier", case_ffd_keyframed),
    ("FFD, moving lattice (rebind each frame)", "Lattice modifier", case_ffd_moving),
    ("Taper", "Simple Deform taper", case_global('TAPER', 'TAPER', [0.0, 0.5], "start_scale")),
    ("Twist", "Simple Deform twist", case_global('TWIST', 'TWIST', [0.0, 2.0], "twist_factor")),
    ("Bend", "Simple Deform bend", case_global('BEND', 'BEND', [0.0, 0.8], "bend_rate")),
    ("Warp, keyframed displacement", "Warp modifier", case_warp),
    ("3-deformer stack (twist, FFD, taper)", "3 native modifiers", case_stack3),
    ("Idle frame change, 5-deformer stack", "plain mesh", case_idle),
)


# -- timing ------------------------------------------------------------------------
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


def measure(build, side, rounds, frames_per_round):
    bpy.ops.wm.read_homefile(use_empty=True)
    install()
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = FRAMES
    morph, native = build(side)
    results = {"morph": [], "native": []}
    frames = list(range(2, 2 + frames_per_round))
    for _ in range(rounds):
        for key, obj in (("morph", morph), ("native", native)):
            only_visible((morph, native), obj)
            time_frames(scene, obj, frames[:2])   # warm-up
            results[key].append(time_frames(scene, obj, frames))
    live = addon("operators.live")
    problems = live.problems(morph)
    if problems:
        raise SystemExit(f"bench: a Morph deformer did not evaluate: {problems}")
    extra = {}
    cache = live._caches.get(live.object_key(morph))
    if cache is not None and cache.bindings:
        binding = next(iter(cache.bindings.values()))[2]
        extra["ffd_bytes_per_vertex"] = binding.nbytes / len(morph.data.vertices)
    return len(morph.data.vertices), {k: statistics.median(v) * 1000.0 for k, v in results.items()}, extra


def output_path_ms(side, frames=20):
    """The floor of Morph's output: writing a live shape key in frame_change_post and Blender
    re-evaluating the mesh with it, with no deformation maths at all (median per frame)."""
    bpy.ops.wm.read_homefile(use_empty=True)
    obj = grid(side, "Output")
    obj.shape_key_add(name="Basis")
    key = obj.shape_key_add(name="Live")
    key.value = 1.0
    co = np.empty(len(obj.data.vertices) * 3, dtype=np.float32)
    obj.data.vertices.foreach_get("co", co)

    def write(scene, depsgraph=None):
        key.points.foreach_set("co", co)
        obj.data.shape_keys.update_tag()

    bpy.app.handlers.frame_change_post.append(write)
    try:
        return time_frames(bpy.context.scene, obj, list(range(2, 2 + frames))) * 1000.0
    finally:
        bpy.app.handlers.frame_change_post.remove(write)


def hop_rebind_ms(side):
    warp = addon("morph_addon.warp")
    bpy.ops.wm.read_homefile(use_empty=True)
    obj = grid(side, "Hops")
    edges = np.empty(len(obj.data.edges) * 2, dtype=np.int64)
    obj.data.edges.foreach_get("vertices", edges)
    start = time.perf_counter()
    warp.hop_distance(edges.reshape(-1, 2), len(obj.data.vertices), [0])
    return (time.perf_counter() - start) * 1000.0


def machine():
    info = {"machine": f"{platform.machine()}, {os.cpu_count()} cores, {platform.system()}",
            "blender": bpy.app.version_string, "python": platform.python_version(),
            "numpy": np.__version__}
    try:
        blas = np.show_config(mode="dicts").get("Build Dependencies", {}).get("blas", {})
        info["blas"] = f"{blas.get('name', '?')} {blas.get('version', '')}".strip()
    except (TypeError, AttributeError):
        info["blas"] = "unknown"
    return info


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--sizes", default="16,65,262",
                        help="mesh sizes in thousands of vertices, e.g. 16,65,262,1048")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--frames", type=int, default=7)
    parser.add_argument("--out", default=os.path.join(REPO, "docs"))
    argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else sys.argv[1:]
    args = parser.parse_args(argv)
    sizes = [int(s) for s in args.sizes.split(",")]
    rows, extras = [], {}
    for label, native_label, build in CASES:
        for size in sizes:
            side = int(round((size * 1024) ** 0.5))
            count, ms, extra = measure(build, side, args.rounds, args.frames)
            extras.update(extra)
            idle = label.startswith("Idle")
            value = ms["morph"] - ms["native"] if idle else ms["morph"] / ms["native"]
            rows.append({"case": label, "native": native_label, "vertices": count,
                         "morph_ms": ms["morph"], "native_ms": ms["native"],
                         ("addon_cost_ms" if idle else "ratio"): value})
            shown = f"add-on cost {value:.3f} ms" if idle else f"ratio {value:.2f}"
            print(f"{label:42s} {count:>9,} vertices: Morph {ms['morph']:8.2f} ms, "
                  f"{native_label} {ms['native']:8.2f} ms, {shown}", flush=True)
    hops = {size: hop_rebind_ms(int(round((size * 1024) ** 0.5))) for size in sizes}
    floor = {size: output_path_ms(int(round((size * 1024) ** 0.5))) for size in sizes}
    info = machine()
    os.makedirs(args.out, exist_ok=True)
    with open(os.path.join(args.out, "benchmarks.json"), "w") as fh:
        json.dump({"machine": info, "rows": rows, "hop_distance_ms": hops,
                   "output_path_ms": floor, **extras}, fh, indent=2)
    lines = ["# Benchmarks", "",
             "Made by `python dev.py bench`; absolute times are this machine's, the ratio "
             "(Morph / Blender native) is what counts.", "",
             "Machine: " + "; ".join(f"{k} {v}" for k, v in info.items()), "",
             "End to end per frame (`frame_set` until the evaluated mesh is available), median.",
             "", "| case | Blender native | vertices | Morph (ms) | native (ms) | ratio |",
             "| --- | --- | ---: | ---: | ---: | ---: |"]
    for r in rows:
        last = (f"add-on cost {r['addon_cost_ms']:.3f} ms" if "addon_cost_ms" in r
                else f"{r['ratio']:.2f}")
        lines.append(f"| {r['case']} | {r['native']} | {r['vertices']:,} | {r['morph_ms']:.2f} | "
                     f"{r['native_ms']:.2f} | {last} |")
    lines += ["", "Other figures:", ""]
    if "ffd_bytes_per_vertex" in extras:
        lines.append(f"- FFD 4x4x4 binding cache: {extras['ffd_bytes_per_vertex']:.1f} bytes per vertex")
    for size, ms in hops.items():
        lines.append(f"- Hop-distance rebind (warp seeds), {size}k-vertex grid: {ms:.1f} ms")
    for size, ms in floor.items():
        lines.append(f"- Output floor, {size}k-vertex grid: {ms:.2f} ms per frame")
    lines += ["", "The output floor is the time to write the live shape key and have Blender "
              "re-evaluate the mesh, with no deformation maths at all. Python add-ons cannot "
              "register modifiers, so every Morph deformer pays it; next to the cheapest native "
              "modifiers (Simple Deform, Warp) it is most of their whole time, which is what "
              "keeps those ratios above 1.", "",
              "Not measured yet: sphere mapping (not built) and ray sampling against "
              "`mathutils.bvhtree.BVHTree.ray_cast`."]
    with open(os.path.join(args.out, "benchmarks.md"), "w") as fh:
        fh.write("\n".join(lines) + "\n")
    print(f"Wrote {os.path.join(args.out, 'benchmarks.md')}")
    sys.stdout.flush()
    os._exit(0)


if __name__ == "__main__":
    main()
