# SPDX-License-Identifier: GPL-3.0-or-later
"""Benchmark: Morph next to Blender's own C modifiers, same mesh, same process.

Run with ``python dev.py bench`` (Blender 5.3 as a module, the extension installed from
the built zip into a throw-away user folder). For each mesh size and each case, one grid
is deformed by Morph and an identical grid by the native modifiers doing the same work.
Each side is timed end to end: ``scene.frame_set(f)`` until the evaluated mesh is
available, the median over the measured frames after a warm-up; the sides alternate over
several rounds and only the measured object is visible while it is measured.

Two more measurements run once, not per size: ray sampling (``ray_mesh_hits``, 40k rays
from the centre of a ~100k-triangle star-shaped mesh) next to
``mathutils.bvhtree.BVHTree`` on the same rays, and sphere mapping (``sphere_map``) of a
~20k-vertex mesh that is not star-shaped. Every row is checked against its target
(``TARGETS``, ``RAY_TARGET``, ``SPHERE_TARGET_S``).

Writes ``docs/benchmarks.md`` (Markdown tables with machine, Blender and numpy/BLAS
information) and ``docs/benchmarks.json``. Absolute times are this machine's; the ratios
are what counts. ``-- --sizes 16 --rounds 1 --frames 3`` runs a quick check,
``--only ffd,ray`` only the cases whose names contain one of the words (``ray`` and
``sphere`` name the two extra measurements). The default sizes, 16k, 65k, 262k and 1M
vertices, give the ratios at 262k and 1M the performance issue asks for (the 1M grids take
about 1.5 GB and a few minutes).
"""

import argparse
import importlib
import json
import math
import os
import platform
import resource
import statistics
import sys
import time

import bpy
import numpy as np

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
ADDON = "bl_ext.user_default.morph"
FRAMES = (1, 60)

# Targets of the performance issue, per case: the largest Morph / native time ratio (the
# idle case: the largest add-on cost per frame in ms). The issue sets them at 262k and 1M
# vertices (sizes >= TARGET_MIN_SIZE_K); smaller sizes are shown for information.
RATIO_TARGET = 1.5
IDLE_TARGET_MS = 0.5
TARGETS = {           # case label -> its own ratio target where it differs from RATIO_TARGET
    "FFD 4x4x4, keyframed control points": 0.7,
    "3-deformer stack (twist, FFD, taper)": 1.0,
}
TARGET_MIN_SIZE_K = 262
# Ray sampling: at most this many times BVHTree's time (build + ray_cast, the fair
# comparison, since Morph's time includes building its grid).
RAY_TARGET = 3.0
# Sphere mapping of the ~20k-vertex non-star-shaped mesh: at most this many seconds, and
# no fold-over.
SPHERE_TARGET_S = 10.0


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
    co = np.empty(len(morph.data.vertices) * 3)
    morph.data.vertices.foreach_get("co", co)
    centre = int(np.argmin(np.linalg.norm(co.reshape(-1, 3), axis=1)))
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


def bumpy_sphere(lat=224, lon=224):
    """A closed star-shaped UV sphere with radial bumps (``2 lon (lat - 1)`` triangles:
    99,904 by default), star-shaped from the origin: every triangle's cone from the origin
    is its unit sphere triangle's, so every ray from the origin hits it once."""
    phi = np.pi * np.arange(1, lat) / lat
    theta = 2 * np.pi * np.arange(lon) / lon
    ring = np.stack((np.sin(phi)[:, None] * np.cos(theta), np.sin(phi)[:, None] * np.sin(theta),
                     np.broadcast_to(-np.cos(phi)[:, None], (lat - 1, lon))), axis=2)
    d = np.concatenate(([[0.0, 0.0, -1.0]], ring.reshape(-1, 3), [[0.0, 0.0, 1.0]]))
    r = 1.0 + 0.25 * np.sin(5 * d[:, 0]) * np.cos(4 * d[:, 1]) + 0.1 * np.sin(13 * d[:, 2])
    top = len(d) - 1
    idx = 1 + np.arange((lat - 1) * lon).reshape(lat - 1, lon)
    nxt = np.roll(idx, -1, axis=1)
    quads = [np.stack((idx[:-1], nxt[:-1], nxt[1:]), 2), np.stack((idx[:-1], nxt[1:], idx[1:]), 2)]
    faces = np.concatenate([np.stack((np.zeros(lon, int), nxt[0], idx[0]), 1)]
                           + [q.reshape(-1, 3) for q in quads]
                           + [np.stack((np.full(lon, top), idx[-1], nxt[-1]), 1)])
    return d * r[:, None], faces.astype(np.int64)


def ray_sampling(runs):
    """``ray_mesh_hits`` next to ``BVHTree.FromPolygons`` + ``ray_cast`` on the same 40,962
    rays (the level-6 icosphere directions star-shaped morphing uses) from the centre of a
    ~100k-triangle star-shaped mesh; medians of ``runs`` runs, in ms."""
    from mathutils import Vector
    from mathutils.bvhtree import BVHTree
    star = importlib.import_module(f"{ADDON}.morph_addon.morph.star")
    v, f = bumpy_sphere()
    dirs, _ = star.sphere_directions(6)
    origin = np.zeros(3)
    star_shaped, blocking = star.is_star_shaped(v, f, origin)
    ours, build, cast = [], [], []
    for _ in range(runs):
        start = time.perf_counter()
        r = star.ray_mesh_hits(v, f, origin, dirs)
        ours.append(time.perf_counter() - start)
    verts, polys, rays, o = v.tolist(), f.tolist(), dirs.tolist(), Vector(origin)
    for _ in range(runs):
        start = time.perf_counter()
        tree = BVHTree.FromPolygons(verts, polys, all_triangles=True)
        build.append(time.perf_counter() - start)
        start = time.perf_counter()
        hits = [tree.ray_cast(o, Vector(d)) for d in rays]
        cast.append(time.perf_counter() - start)
    # ray_cast gives the NEAREST hit, ray_mesh_hits the farthest: from the kernel of a
    # star-shaped mesh there is one hit per ray, so they agree (to BVHTree's float32).
    theirs = np.array([np.nan if h[3] is None else h[3] for h in hits])
    ms = {k: statistics.median(x) * 1000.0 for k, x in (("morph", ours), ("build", build),
                                                        ("cast", cast))}
    fair = ms["morph"] / (ms["build"] + ms["cast"])
    return {"triangles": int(len(f)), "rays": int(len(dirs)), "star_shaped": bool(star_shaped),
            "blocking_faces": int(blocking), "morph_ms": ms["morph"], "bvh_build_ms": ms["build"],
            "bvh_cast_ms": ms["cast"], "ratio_build_cast": fair,
            "ratio_cast": ms["morph"] / ms["cast"], "bvh_misses": int(np.isnan(theirs).sum()),
            "max_abs_diff": float(np.nanmax(np.abs(theirs - r))), "target": RAY_TARGET,
            "met": bool(fair <= RAY_TARGET)}


def sphere_mapping():
    """``sphere_map`` of the ~20k-vertex non-star-shaped helix (one run, seconds) and the
    fold-overs of its result; ``{"available": False}`` while the code is not there."""
    try:
        sphere = importlib.import_module(f"{ADDON}.morph_addon.morph.sphere")
        if REPO not in sys.path:
            sys.path.insert(0, REPO)
        nonstar = importlib.import_module("tests.core.nonstar_meshes")
        v, f = nonstar.helix_20k()
    except (ImportError, AttributeError) as exc:
        return {"available": False, "why": f"{type(exc).__name__}: {exc}"}
    row = {"available": True, "mesh": "helix_20k (tests/core/nonstar_meshes.py)",
           "vertices": int(len(v)), "faces": int(len(f)), "target_s": SPHERE_TARGET_S}
    start = time.perf_counter()
    try:
        s = sphere.sphere_map(v, f)
    except ValueError as exc:
        row.update(seconds=time.perf_counter() - start, fold_overs=None, error=str(exc),
                   met=False)
        return row
    row["seconds"] = time.perf_counter() - start
    row["fold_overs"] = int(sphere.fold_overs(s, f))
    row["met"] = bool(row["seconds"] <= SPHERE_TARGET_S and row["fold_overs"] == 0)
    return row


def peak_rss_mb():
    """Peak resident memory of this process so far (MB)."""
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return peak / (1024.0 * 1024.0) if sys.platform == "darwin" else peak / 1024.0


def target_of(label):
    """``(kind, limit)`` of a case: ("cost", ms) for the idle case, else ("ratio", x)."""
    if label.startswith("Idle"):
        return "cost", IDLE_TARGET_MS
    return "ratio", TARGETS.get(label, RATIO_TARGET)


def wanted(name, only):
    return not only or any(word in name.lower() for word in only)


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


def _mark(met):
    return "met" if met else "**not met**"


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--sizes", default="16,65,262,1048",
                        help="mesh sizes in thousands of vertices, e.g. 16,65,262,1048")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--frames", type=int, default=7)
    parser.add_argument("--ray-runs", type=int, default=5,
                        help="runs of the ray sampling measurement (median)")
    parser.add_argument("--only", default="",
                        help="comma-separated words: only cases whose names contain one "
                             "(e.g. ffd,twist,ray,sphere)")
    parser.add_argument("--out", default=os.path.join(REPO, "docs"))
    argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else sys.argv[1:]
    args = parser.parse_args(argv)
    sizes = [int(s) for s in args.sizes.split(",")]
    only = [w.strip().lower() for w in args.only.split(",") if w.strip()]
    install()
    rows, extras = [], {}
    for label, native_label, build in CASES:
        if not wanted(label, only):
            continue
        kind, limit = target_of(label)
        for size in sizes:
            side = int(round((size * 1024) ** 0.5))
            count, ms, extra = measure(build, side, args.rounds, args.frames)
            extras.update(extra)
            idle = kind == "cost"
            value = ms["morph"] - ms["native"] if idle else ms["morph"] / ms["native"]
            targeted = size >= TARGET_MIN_SIZE_K
            rows.append({"case": label, "native": native_label, "size_k": size,
                         "vertices": count, "morph_ms": ms["morph"], "native_ms": ms["native"],
                         ("addon_cost_ms" if idle else "ratio"): value,
                         "target": limit if targeted else None,
                         "met": bool(value <= limit) if targeted else None})
            shown = f"add-on cost {value:.3f} ms" if idle else f"ratio {value:.2f}"
            verdict = (f"target <= {limit:g}: {'met' if value <= limit else 'NOT met'}"
                       if targeted else "no target at this size")
            print(f"{label:42s} {count:>9,} vertices: Morph {ms['morph']:8.2f} ms, "
                  f"{native_label} {ms['native']:8.2f} ms, {shown} ({verdict})", flush=True)
    grids = bool(rows)
    hops = ({size: hop_rebind_ms(int(round((size * 1024) ** 0.5))) for size in sizes}
            if grids else {})
    floor = ({size: output_path_ms(int(round((size * 1024) ** 0.5))) for size in sizes}
             if grids else {})
    ray = ray_sampling(args.ray_runs) if wanted("ray sampling", only) else None
    if ray:
        print(f"Ray sampling {ray['rays']:,} rays x {ray['triangles']:,} triangles: Morph "
              f"{ray['morph_ms']:.1f} ms, BVHTree build {ray['bvh_build_ms']:.1f} ms + "
              f"ray_cast {ray['bvh_cast_ms']:.1f} ms, ratio {ray['ratio_build_cast']:.2f} "
              f"(cast only {ray['ratio_cast']:.2f}), max |diff| {ray['max_abs_diff']:.2g}",
              flush=True)
    sphere = sphere_mapping() if wanted("sphere mapping", only) else None
    if sphere:
        print("Sphere mapping: " + (f"{sphere['seconds']:.2f} s, fold-overs "
                                    f"{sphere['fold_overs']}" if sphere["available"]
                                    else f"not available ({sphere['why']})"), flush=True)
    info = machine()
    info["peak RSS"] = f"{peak_rss_mb():.0f} MB"
    os.makedirs(args.out, exist_ok=True)
    with open(os.path.join(args.out, "benchmarks.json"), "w") as fh:
        json.dump({"machine": info, "targets": {"ratio": RATIO_TARGET, "idle_ms": IDLE_TARGET_MS,
                                                "per_case": TARGETS, "ray": RAY_TARGET,
                                                "sphere_s": SPHERE_TARGET_S},
                   "rows": rows, "hop_distance_ms": hops, "output_path_ms": floor,
                   "ray_sampling": ray, "sphere_mapping": sphere, **extras}, fh, indent=2)
    lines = ["# Benchmarks", "",
             "Made by `python dev.py bench`; absolute times are this machine's, the ratio "
             "(Morph / Blender native) is what counts.", "",
             "Machine: " + "; ".join(f"{k} {v}" for k, v in info.items()), ""]
    if rows:
        lines += ["End to end per frame (`frame_set` until the evaluated mesh is available), "
                  f"median. Targets (at {TARGET_MIN_SIZE_K}k vertices and more): ratio <= "
                  f"{RATIO_TARGET:g} unless the row says otherwise (the idle frame: add-on "
                  f"cost <= {IDLE_TARGET_MS:g} ms).", "",
                  "| case | Blender native | vertices | Morph (ms) | native (ms) | ratio "
                  "| target |", "| --- | --- | ---: | ---: | ---: | ---: | --- |"]
        for r in rows:
            unit = " ms" if "addon_cost_ms" in r else ""
            last = (f"add-on cost {r['addon_cost_ms']:.3f} ms" if unit
                    else f"{r['ratio']:.2f}")
            goal = ("(no target at this size)" if r["target"] is None
                    else f"<= {r['target']:g}{unit}: {_mark(r['met'])}")
            lines.append(f"| {r['case']} | {r['native']} | {r['vertices']:,} | "
                         f"{r['morph_ms']:.2f} | {r['native_ms']:.2f} | {last} | {goal} |")
        lines += ["", "Targets met per size:", ""]
        for size in sizes:
            if size < TARGET_MIN_SIZE_K:
                continue
            mine = [r for r in rows if r["size_k"] == size]
            missed = [r["case"] for r in mine if not r["met"]]
            lines.append(f"- {mine[0]['vertices']:,} vertices: {len(mine) - len(missed)} of "
                         f"{len(mine)}" + (f" (not met: {', '.join(missed)})" if missed else ""))
    if ray or sphere:
        lines += ["", "Morphing, measured once:", "",
                  "| measurement | Morph | Blender / reference | result | target |",
                  "| --- | ---: | ---: | --- | --- |"]
    if ray:
        lines.append(
            f"| ray sampling, {ray['rays']:,} rays vs {ray['triangles']:,} triangles "
            f"(`ray_mesh_hits`) | {ray['morph_ms']:.1f} ms | BVHTree build "
            f"{ray['bvh_build_ms']:.1f} ms + ray_cast {ray['bvh_cast_ms']:.1f} ms | ratio "
            f"{ray['ratio_build_cast']:.2f} vs build + cast ({ray['ratio_cast']:.2f} vs cast "
            f"only); max abs difference {ray['max_abs_diff']:.2g} | <= {RAY_TARGET:g} x "
            f"build + cast: {_mark(ray['met'])} |")
    if sphere:
        if not sphere["available"]:
            lines.append(f"| sphere mapping, 20k vertices, non-star-shaped | not available | "
                         f"| | <= {SPHERE_TARGET_S:g} s, 0 fold-overs |")
        else:
            result = (f"{sphere['fold_overs']} fold-overs" if sphere["fold_overs"] is not None
                      else f"failed: {sphere['error']}")
            lines.append(f"| sphere mapping (`sphere_map`), {sphere['vertices']:,}-vertex "
                         f"non-star-shaped helix | {sphere['seconds']:.2f} s | | {result} | "
                         f"<= {SPHERE_TARGET_S:g} s, 0 fold-overs: {_mark(sphere['met'])} |")
    if ray:
        lines += ["", f"Ray sampling: {ray['rays']:,} directions (level-6 icosphere, as "
                  "star-shaped morphing uses) from the centre of a bumpy UV sphere, "
                  f"star-shaped from it ({'checked' if ray['star_shaped'] else 'NOT'} with "
                  "`is_star_shaped`); medians of "
                  f"{args.ray_runs} runs. Morph's time includes building its bucket grid, so "
                  "the fair comparison, which the target uses, is against BVHTree's build + "
                  "ray_cast (the Python loop over the rays is part of using BVHTree from a "
                  "script; the mesh is handed to it as prepared lists). BVHTree returns the "
                  "nearest hit and `ray_mesh_hits` the farthest; from the kernel of a "
                  "star-shaped mesh there is one hit per ray, so they agree, to BVHTree's "
                  "single precision."]
    lines += ["", "Other figures:", ""]
    if "ffd_bytes_per_vertex" in extras:
        lines.append(f"- FFD 4x4x4 binding cache: {extras['ffd_bytes_per_vertex']:.1f} bytes per vertex")
    for size, ms in hops.items():
        lines.append(f"- Hop-distance rebind (warp seeds), {size}k-vertex grid: {ms:.1f} ms")
    for size, ms in floor.items():
        lines.append(f"- Output floor, {size}k-vertex grid: {ms:.2f} ms per frame")
    lines.append(f"- Peak resident memory of the benchmark process: {info['peak RSS']}")
    if floor:
        lines += ["", "The output floor is the time to write the live shape key and have Blender "
                  "re-evaluate the mesh, with no deformation maths at all. Python add-ons cannot "
                  "register modifiers, so every Morph deformer pays it; next to the cheapest "
                  "native modifiers (Simple Deform, Warp) it is most of their whole time, which "
                  "is what keeps those ratios above 1. `bench/output_probe.py` measured where it "
                  "goes (262k vertices, Blender 5.3): Blender evaluates the mesh once per frame "
                  "for Morph as for a native modifier (not twice), but that evaluation mixes the "
                  "shape keys and copies the Key's blocks (1.2 ms with two free cores, 2.1 ms "
                  "with one; about 0.35 ms more per further shape key), and Morph's Python around "
                  "the maths adds about 0.45 ms. The native Warp modifier takes 0.8-1.1 ms in "
                  "all, so warp stays near 2x even with free maths; taper's and bend's numpy "
                  "maths (1.3 and 3.1 ms, one thread) exceed what is left under 1.5x. Blender's "
                  "modifiers use both cores and numpy one, so those ratios move with the load "
                  "(taper measured 1.38 with one core free, 1.72 with two)."]
    with open(os.path.join(args.out, "benchmarks.md"), "w") as fh:
        fh.write("\n".join(lines) + "\n")
    print(f"Wrote {os.path.join(args.out, 'benchmarks.md')}")


if __name__ == "__main__":
    main()
    sys.stdout.flush()
    os._exit(0)   # the bpy module can crash at interpreter exit (see tests/run.py)
