# SPDX-License-Identifier: GPL-3.0-or-later
"""Benchmark: Morph next to Blender's own C modifiers, same mesh, same process.

Run with ``python dev.py bench`` (Blender 5.3 as a module, the extension installed from
the built zip into a throw-away user folder). For each mesh size and each case, one mesh
is deformed by Morph and an identical mesh by the native modifiers doing the same work.
Each side is timed end to end: ``scene.frame_set(f)`` until the evaluated mesh is
available, the median over the measured frames of a round after a warm-up. Morph's frame
handler is off while the native side is measured (it evaluates every stack in the scene,
hidden objects too; earlier versions of this benchmark let the native side pay for it). Rounds
alternate (Morph, then native, then the output floor, ``--rounds`` times, 5 by default; only
the measured object is visible while it is measured); each round gives one ratio, and the
table shows the median, min and max of the rounds' ratios. Targets are checked on the median
ratio. The output floor (a plain copy of the row's mesh whose live shape key a frame handler
writes, no maths: what any Morph frame costs at least) is measured in the same rounds, so a
row missing its target is explained against a floor taken in the same machine state.

The meshes: a flat grid (``primitive_grid_add``) and, for the FFD rows that name it, a
closed UV sphere of about the same vertex count built directly with ``foreach_set``. The FFD
rows with 8^3 and 17^3 lattices also give Morph's multiply-adds per second (``N x
points x 3`` per frame, end to end) next to one numpy float32 GEMM of the same shape
(``(N, points) @ (points, 3)``, measured in the same process, in row blocks when the full
matrix would not fit). The 2D grid and polyline rows have no native counterpart: their ms
per frame and ns per vertex are compared with the previous ``docs/benchmarks.json``
(``--baseline``) when it has the same row.

Measured once, not per size: ray sampling (``ray_mesh_hits``, 40k rays from the centre of a
~100k-triangle star-shaped mesh) next to ``mathutils.bvhtree.BVHTree`` on the same rays;
star-shaped morphing of a ~100k-vertex pair (``morph_addon.morphing.correspond(method="star")``,
what Morph Objects runs); sphere mapping (``sphere_map``) of a ~100k-vertex mesh that is not
star-shaped; and a sphere-mapped morph of a ~100k-vertex non-star-shaped pair
(``correspond(method="sphere")``). Every row is checked against its target (``TARGETS``).

The header gives the machine's load (``os.getloadavg``) at the start and the end, and the
free cores (``cpu_count - load``): the machine may be shared, and Blender's modifiers use
every core while numpy uses one unless Morph splits the work (``morph_addon.parallel``).

Writes ``docs/benchmarks.md`` (Markdown tables with machine, Blender and numpy/BLAS
information) and ``docs/benchmarks.json``. Absolute times are this machine's; the ratios
are what counts. ``-- --sizes 16 --rounds 1 --frames 3`` runs a quick check,
``--only ffd,ray`` only the cases whose names contain one of the words (``ray``, ``star``,
``sphere`` name the measurements done once). The default sizes, 262k and 1M vertices, are
those the performance issue sets its targets at (the 1M meshes take about 1.5 GB and the
whole run a quarter of an hour).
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

# Targets of the performance issue (issue 15), per case: ("ratio", x) = Morph / native time
# ratio at most x (median of the rounds); ("macs", x) = Morph's multiply-adds per second at
# least x times one numpy GEMM's; ("cost", ms) = the add-on's own cost per frame at most ms;
# ("held", x) = ms per frame at most x times the baseline's. The issue sets them at 262k
# and 1M vertices (sizes >= TARGET_MIN_SIZE_K); smaller sizes are shown for information.
TARGETS = {
    "FFD 4x4x4, all 64 points keyframed, grid": ("ratio", 0.5),
    "FFD 4x4x4, all 64 points keyframed, closed sphere": ("ratio", 0.5),
    "FFD 8x8x8, all points keyframed": ("macs", 0.5),
    "FFD 17x17x17, all points keyframed": ("macs", 0.5),
    "FFD, moving lattice (rebind each frame)": ("ratio", 1.0),
    "Taper": ("ratio", 1.2),
    "Twist": ("ratio", 1.2),
    "Bend": ("ratio", 1.2),
    "Warp, keyframed displacement": ("ratio", 2.0),
    "3-deformer stack (twist, FFD, taper)": ("ratio", 0.6),
    "2D grid, all points keyframed": ("held", 1.1),
    "Polyline, all points keyframed": ("held", 1.1),
    "Idle frame change, 5-deformer stack": ("cost", 0.5),
}
TARGET_MIN_SIZE_K = 262
# Measured once: ray sampling at most RAY_TARGET x BVHTree's build + ray_cast; the others
# at most this many seconds (sphere mapping also with no fold-over).
RAY_TARGET = 3.0
ONCE_TARGETS_S = {"star": 5.0, "sphere_map": 10.0, "sphere_morph": 20.0}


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


def sphere_arrays(vertex_count):
    """A closed UV sphere of radius 1 with about ``vertex_count`` vertices: ``rings`` rings
    of ``2 rings`` vertices and two poles; quads between rings, triangle fans at the poles.
    Returns (co (N, 3) float32, loop_start (F,), loop vertex indices)."""
    rings = max(3, int(round(math.sqrt(max(vertex_count - 2, 18) / 2.0))))
    lon = 2 * rings
    phi = np.pi * np.arange(1, rings + 1) / (rings + 1)
    theta = 2 * np.pi * np.arange(lon) / lon
    ring = np.stack((np.sin(phi)[:, None] * np.cos(theta), np.sin(phi)[:, None] * np.sin(theta),
                     np.broadcast_to(-np.cos(phi)[:, None], (rings, lon))), axis=2)
    co = np.concatenate(([[0.0, 0.0, -1.0]], ring.reshape(-1, 3), [[0.0, 0.0, 1.0]]))
    top = len(co) - 1
    idx = 1 + np.arange(rings * lon).reshape(rings, lon)
    nxt = np.roll(idx, -1, axis=1)
    quads = np.stack((idx[:-1], nxt[:-1], nxt[1:], idx[1:]), axis=2).reshape(-1, 4)
    bottom = np.stack((np.zeros(lon, np.int64), nxt[0], idx[0]), axis=1)
    cap = np.stack((np.full(lon, top), idx[-1], nxt[-1]), axis=1)
    loops = np.concatenate((bottom.ravel(), quads.ravel(), cap.ravel())).astype(np.int32)
    sizes = np.concatenate((np.full(lon, 3), np.full(len(quads), 4), np.full(lon, 3)))
    starts = np.concatenate(([0], np.cumsum(sizes)[:-1])).astype(np.int32)
    return co.astype(np.float32), starts, loops


def closed_sphere(vertex_count, name):
    """A closed UV sphere mesh object built with foreach_set (primitive_uv_sphere_add at
    these sizes takes about a minute)."""
    co, starts, loops = sphere_arrays(vertex_count)
    mesh = bpy.data.meshes.new(name)
    mesh.vertices.add(len(co))
    mesh.vertices.foreach_set("co", co.ravel())
    mesh.loops.add(len(loops))
    mesh.loops.foreach_set("vertex_index", loops)
    mesh.polygons.add(len(starts))
    mesh.polygons.foreach_set("loop_start", starts)
    mesh.update(calc_edges=True)
    mesh.validate()
    obj = bpy.data.objects.new(name, mesh)
    bpy.context.scene.collection.objects.link(obj)
    bpy.context.view_layer.objects.active = obj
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


def lattice(name, animate_points=True, points=4, scale=(2.2, 2.2, 1.0), all_points=False):
    """A lattice of ``points``^3 points; ``animate_points``: 8 inner points keyframed (lifted
    by 0.8 at the last frame), or with ``all_points`` every point keyframed (a smooth
    displacement field, different for each point)."""
    bpy.ops.object.add(type='LATTICE')
    lat = bpy.context.object
    lat.name = name
    lat.data.points_u = lat.data.points_v = lat.data.points_w = points
    lat.scale = scale
    if all_points:
        for index, point in enumerate(lat.data.points):
            x, y, z = point.co
            lift = (0.15 * math.sin(3.0 * x + 1.0) * math.cos(2.0 * y),
                    0.15 * math.cos(2.0 * z + 0.5 * x), 0.3 * math.sin(2.0 * x + 3.0 * y))
            for frame, amount in zip(FRAMES, (0.0, 1.0)):
                point.co_deform = tuple(c + amount * d for c, d in zip((x, y, z), lift))
                lat.data.keyframe_insert(f"points[{index}].co_deform", frame=frame)
    elif animate_points:
        for frame, lift in zip(FRAMES, (0.0, 0.8)):
            for index in (5, 6, 9, 10, 21, 22, 25, 26):
                point = lat.data.points[index]
                point.co_deform = (point.co[0], point.co[1], point.co[2] + lift)
                lat.data.keyframe_insert(f"points[{index}].co_deform", frame=frame)
    return lat


def simple_deform(obj, method, values, prop="angle"):
    mod = obj.modifiers.new(method.title(), 'SIMPLE_DEFORM')
    mod.deform_method = method
    mod.deform_axis = 'Z'
    prop_name = "factor" if method in ('TAPER', 'STRETCH') else "angle"
    for frame, value in zip(FRAMES, values):
        setattr(mod, prop_name, value)
        mod.keyframe_insert(prop_name, frame=frame)
    return mod


# -- cases: each returns (morph object, native object) -------------------------------
def case_ffd_all(points, mesh="grid"):
    def build(side):
        if mesh == "sphere":
            lat = lattice("Tool", points=points, scale=(2.2, 2.2, 2.2), all_points=True)
            morph = closed_sphere(side * side, "Morph")
            native = closed_sphere(side * side, "Native")
        else:
            lat = lattice("Tool", points=points, all_points=True)
            morph, native = grid(side, "Morph"), grid(side, "Native")
        morph_deformer(morph, 'FFD', lattice_object=lat)
        native.modifiers.new("Lattice", 'LATTICE').object = lat
        return morph, native
    build.points = points
    return build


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


def case_grid2d(side):
    """A 2D grid deformer (8 x 8 cells) with every grid point keyframed; the other side is
    the plain mesh (no native counterpart)."""
    morph, native = grid(side, "Morph"), grid(side, "Native")
    bpy.context.view_layer.objects.active = morph
    bpy.ops.morph.add_grid2d(cells=(8, 8), plane='XY')
    lat = morph.morph.deformers[morph.morph.active_index].grid_object
    for index, point in enumerate(lat.data.points):
        x, y, z = point.co
        for frame, amount in zip(FRAMES, (0.0, 1.0)):
            point.co_deform = (x + amount * 0.05 * math.sin(3 * y), y + amount * 0.05 * x, z)
            lat.data.keyframe_insert(f"points[{index}].co_deform", frame=frame)
    return morph, native


def case_polyline(side):
    """A polyline deformer (a straight line of 9 points) with every point keyframed; the
    other side is the plain mesh."""
    morph, native = grid(side, "Morph"), grid(side, "Native")
    bpy.context.view_layer.objects.active = morph
    bpy.ops.morph.add_polyline(source='LINE', points=9)
    curve = morph.morph.deformers[morph.morph.active_index].curve_object
    for point in curve.data.splines[0].points:
        x, y, z, w = point.co
        for frame, amount in zip(FRAMES, (0.0, 1.0)):
            point.co = (x, y + amount * 0.2 * math.sin(2.0 * x), z, w)
            point.keyframe_insert("co", frame=frame)
    return morph, native


def case_idle(side):
    morph, native = grid(side, "Morph"), grid(side, "Native")
    for kind, settings in (('TWIST', {"twist_factor": 0.5}), ('TAPER', {"axis": 'X'}),
                           ('BEND', {"bend_rate": 0.3}), ('MATRIX_FIELD', {}),
                           ('TWIST', {"twist_factor": -0.5})):
        morph_deformer(morph, kind, **settings)
    return morph, native


CASES = (
    ("FFD 4x4x4, all 64 points keyframed, grid", "Lattice modifier", case_ffd_all(4)),
    ("FFD 4x4x4, all 64 points keyframed, closed sphere", "Lattice modifier",
     case_ffd_all(4, "sphere")),
    ("FFD 8x8x8, all points keyframed", "Lattice modifier", case_ffd_all(8)),
    ("FFD 17x17x17, all points keyframed", "Lattice modifier", case_ffd_all(17)),
    ("FFD, moving lattice (rebind each frame)", "Lattice modifier", case_ffd_moving),
    ("Taper", "Simple Deform taper", case_global('TAPER', 'TAPER', [0.0, 0.5], "start_scale")),
    ("Twist", "Simple Deform twist", case_global('TWIST', 'TWIST', [0.0, 2.0], "twist_factor")),
    ("Bend", "Simple Deform bend", case_global('BEND', 'BEND', [0.0, 0.8], "bend_rate")),
    ("Warp, keyframed displacement", "Warp modifier", case_warp),
    ("3-deformer stack (twist, FFD, taper)", "3 native modifiers", case_stack3),
    ("2D grid, all points keyframed", "plain mesh", case_grid2d),
    ("Polyline, all points keyframed", "plain mesh", case_polyline),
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


def fresh_scene():
    bpy.ops.wm.read_homefile(use_empty=True)
    install()
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = FRAMES
    return scene


class Split:
    """Times Morph's frame handler and the deformers' evaluation (``live._apply``: the maths
    and the little Python around each deformer) per frame while it is active, so a row
    can say where its frame goes: deformers, the rest of the handler (reading, signature,
    writing the live key), and Blender (the rest of ``frame_set``: animation, depsgraph,
    the mesh evaluation with the shape key)."""

    def __init__(self):
        self.live = addon("operators.live")
        self.handlers = addon("operators.handlers")
        self.handler_ms, self.apply_ms, self.core_ms = [0.0], [0.0], [0.0]
        # Morph's handler evaluates every stack in the scene, hidden objects too: while
        # the native side is measured it is switched off, or the native time would
        # include Morph's work on the hidden object.
        self.morph_on = True

    def __enter__(self):
        post = bpy.app.handlers.frame_change_post
        self.index = post.index(self.handlers.on_frame_change)
        self.original_handler = post[self.index]
        self.original_apply = self.live._apply
        split = self

        def handler(scene, depsgraph=None):
            if not split.morph_on:
                return
            start = time.perf_counter()
            try:
                split.original_handler(scene, depsgraph)
            finally:
                split.handler_ms[-1] += (time.perf_counter() - start) * 1000.0

        def apply(*args, **kwargs):
            start = time.perf_counter()
            try:
                return split.original_apply(*args, **kwargs)
            finally:
                split.apply_ms[-1] += (time.perf_counter() - start) * 1000.0

        # The kinds call the numpy core through kinds.base.core (each kind module holds the
        # name): timing it splits the deformers' time into the core's calls (validation and
        # maths) and the add-on's Python around them.
        base = addon("operators.kinds.base")
        original_core = base.core

        def core(*args, **kwargs):
            start = time.perf_counter()
            try:
                return original_core(*args, **kwargs)
            finally:
                split.core_ms[-1] += (time.perf_counter() - start) * 1000.0

        prefix = f"{ADDON}.operators.kinds."
        self.core_holders = [m for name, m in sys.modules.items()
                             if name.startswith(prefix) and getattr(m, "core", None) is original_core]
        self.original_core = original_core
        for module in self.core_holders:
            module.core = core
        post[self.index] = handler
        self.live._apply = apply
        return self

    def __exit__(self, *_exc):
        bpy.app.handlers.frame_change_post[self.index] = self.original_handler
        self.live._apply = self.original_apply
        for module in self.core_holders:
            module.core = self.original_core

    def frames(self, scene, obj, frames, record):
        """time_frames with the handler and _apply times of each frame recorded."""
        times = []
        for frame in frames:
            self.handler_ms.append(0.0)
            self.apply_ms.append(0.0)
            self.core_ms.append(0.0)
            start = time.perf_counter()
            scene.frame_set(frame)
            depsgraph = bpy.context.evaluated_depsgraph_get()
            obj.evaluated_get(depsgraph).data.vertices[0].co
            wall = (time.perf_counter() - start) * 1000.0
            times.append(wall)
            if record is not None:
                record.append((wall, self.handler_ms[-1], self.apply_ms[-1], self.core_ms[-1]))
        return statistics.median(times) / 1000.0


class Floor:
    """The output floor: a plain mesh object ``obj`` (no modifiers, no Morph stack; e.g. a
    copy of a row's native mesh, :meth:`copy_of`) given a live shape key that a frame
    handler writes every frame, as Morph's handler does, with no maths; only while ``on``."""

    def __init__(self, obj, on=False):
        self.obj = obj
        obj.shape_key_add(name="Basis")
        self.key = obj.shape_key_add(name="Live")
        self.key.value = 1.0
        self.co = np.empty(len(obj.data.vertices) * 3, dtype=np.float32)
        obj.data.vertices.foreach_get("co", self.co)
        self.on = on

    @classmethod
    def copy_of(cls, source):
        """A Floor on a new object holding a copy of ``source``'s mesh."""
        obj = bpy.data.objects.new("Floor", source.data.copy())
        bpy.context.scene.collection.objects.link(obj)
        return cls(obj)

    def write(self, scene, depsgraph=None):
        if self.on:
            self.key.points.foreach_set("co", self.co)
            self.obj.data.shape_keys.update_tag()

    def __enter__(self):
        bpy.app.handlers.frame_change_post.append(self.write)
        return self

    def __exit__(self, *_exc):
        bpy.app.handlers.frame_change_post.remove(self.write)


def measure(build, side, rounds, frames_per_round, warmup=2):
    """Per-round medians (ms) of both sides and of the output floor (:class:`Floor`),
    alternating Morph, native and floor each round, and the split of Morph's frames (see
    Split)."""
    scene = fresh_scene()
    morph, native = build(side)
    results = {"morph": [], "native": [], "floor": []}
    frames = list(range(2, 2 + frames_per_round))
    record = []
    with Split() as split, Floor.copy_of(native) as floor:
        shown = (morph, native, floor.obj)
        for _ in range(rounds):
            for key, obj in (("morph", morph), ("native", native), ("floor", floor.obj)):
                only_visible(shown, obj)
                split.morph_on = key == "morph"
                floor.on = key == "floor"
                split.frames(scene, obj, frames[:warmup], None)   # warm-up
                took = split.frames(scene, obj, frames, record if key == "morph" else None)
                results[key].append(took * 1000.0)
    results["split"] = {
        "frame_ms": statistics.median(r[0] for r in record),
        "deformers_ms": statistics.median(r[2] for r in record),
        "core_ms": statistics.median(r[3] for r in record),
        "handler_rest_ms": statistics.median(r[1] - r[2] for r in record),
        "blender_ms": statistics.median(r[0] - r[1] for r in record)}
    live = addon("operators.live")
    problems = live.problems(morph)
    if problems:
        raise SystemExit(f"bench: a Morph deformer did not evaluate: {problems}")
    extra = {}
    cache = live._caches.get(live.object_key(morph))
    # the FFD's binding (the memory target is its bytes per vertex)
    ffd_bindings = [entry[2] for entry in (cache.bindings.values() if cache is not None else ())
                    if hasattr(entry[2], "degrees") and hasattr(entry[2], "nbytes")]
    if ffd_bindings:
        extra["binding_bytes_per_vertex"] = ffd_bindings[0].nbytes / len(morph.data.vertices)
    return len(morph.data.vertices), results, extra


def gemm_macs_per_s(rows, points, runs=3, block_bytes=256 * 2 ** 20):
    """Multiply-adds per second of one numpy float32 GEMM ``(rows, points) @ (points, 3)``,
    in row blocks of at most ``block_bytes`` (the full matrix may not fit); best of runs."""
    block = max(1, min(rows, block_bytes // (4 * points)))
    rng = np.random.default_rng(0)
    w = rng.random((block, points), dtype=np.float32)
    c = rng.random((points, 3), dtype=np.float32)
    w @ c
    best = math.inf
    for _ in range(runs):
        start = time.perf_counter()
        w @ c
        best = min(best, time.perf_counter() - start)
    del w
    return block * points * 3 / best, block


def ffd_kernel_profile(count, points=4, runs=7):
    """Where the core's per-frame FFD sum goes at ``count`` points (random, all inside, a
    ``points``^3 lattice, every point displaced): the whole ``FFD.deform`` on the default
    threads and on one, and on one thread its matrix products alone, timed as the kernel
    makes them (``D'^T @ W`` per block, ``_kernel.sizes``); medians of ``runs``."""
    ffd = addon("morph_addon.ffd")
    kernel = addon("morph_addon.ffd._kernel")
    degrees = (points - 1,) * 3
    rng = np.random.default_rng(0)
    pts = rng.random((count, 3)).astype(np.float32)
    box = ((0.0, 0.0, 0.0), (1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
    binding = ffd.FFD(pts, *box, degrees)
    cp = binding.rest_control_points + rng.normal(0.0, 0.05, binding.rest_control_points.shape)
    a, b, f = kernel.plan(degrees)
    k = points * points
    rows = 3 * points
    paired = isinstance(binding._tables, kernel.Paired)
    block, sub = kernel.sizes(degrees, 4, paired)
    dmat = rng.random((rows, k), dtype=np.float32)
    # the binding's own outer products (read from memory, as a frame reads them), or one
    # block's (made in the processor's cache, as a frame makes them)
    w = (binding._tables.pair.reshape(k, count) if paired
         else rng.random((k, block), dtype=np.float32))
    y = np.empty((rows, block), dtype=np.float32)

    def products():
        for lo in range(0, count, block):     # per block, as the kernel makes them
            c = min(block, count - lo)
            start = lo if paired else 0
            kernel.products(dmat, w[:, start:start + c], y[:, :c], sub)

    times = {"deform": [], "deform_1": [], "products_1": []}
    for _ in range(runs):
        for key, call in (("deform", lambda: binding._deform(cp, out_dtype=np.float32)),
                          ("deform_1", lambda: binding._deform(cp, threads=1,
                                                               out_dtype=np.float32)),
                          ("products_1", products)):
            start = time.perf_counter()
            call()
            times[key].append((time.perf_counter() - start) * 1000.0)
    out = {key: statistics.median(v) for key, v in times.items()}
    macs = count * rows * k
    out.update(points=points, products_macs_per_vertex=rows * k, paired=paired,
               macs_per_vertex=kernel.multiply_adds(1, degrees, paired),
               products_gmacs=macs / (out["products_1"] / 1000.0) / 1e9,
               threads=kernel.THREADS or addon("morph_addon.parallel").thread_count())
    return out


def pass_ms(count, runs=15):
    """numpy's time (ms, median of ``runs``) for one pass over ``count`` rows, three ways:
    writing one strided column of a float32 ``(count, 3)`` array from a contiguous one
    (``column``), a contiguous float32 product of ``count`` values (``contiguous``) and a
    copy of the whole ``(count, 3)`` array (``copy``): the units the global deformations'
    blocks are made of."""
    rng = np.random.default_rng(0)
    rows = rng.random((count, 3), dtype=np.float32)
    out = np.empty_like(rows)
    col = rng.random(count, dtype=np.float32)
    res = np.empty_like(col)

    def column():
        out[:, 0] = col

    def contiguous():
        np.multiply(col, col, out=res)

    def copy():
        np.copyto(out, rows)

    times = {"column": [], "contiguous": [], "copy": []}
    for _ in range(runs):
        for key, call in (("column", column), ("contiguous", contiguous), ("copy", copy)):
            start = time.perf_counter()
            call()
            times[key].append((time.perf_counter() - start) * 1000.0)
    return {key: statistics.median(v) for key, v in times.items()}


def output_path_ms(side, frames=20):
    """The floor of Morph's output: writing a live shape key in frame_change_post and Blender
    re-evaluating the mesh with it, with no deformation maths at all (median per frame)."""
    bpy.ops.wm.read_homefile(use_empty=True)
    with Floor(grid(side, "Output"), on=True) as floor:
        return time_frames(bpy.context.scene, floor.obj, list(range(2, 2 + frames))) * 1000.0


def hop_rebind_ms(side):
    warp = addon("morph_addon.warp")
    bpy.ops.wm.read_homefile(use_empty=True)
    obj = grid(side, "Hops")
    edges = np.empty(len(obj.data.edges) * 2, dtype=np.int64)
    obj.data.edges.foreach_get("vertices", edges)
    start = time.perf_counter()
    warp.hop_distance(edges.reshape(-1, 2), len(obj.data.vertices), [0])
    return (time.perf_counter() - start) * 1000.0


def bumpy_sphere(lat=224, lon=224, bumps=(5, 4, 13)):
    """A closed star-shaped UV sphere with radial bumps (``2 lon (lat - 1)`` triangles:
    99,904 by default), star-shaped from the origin: every triangle's cone from the origin
    is its unit sphere triangle's, so every ray from the origin hits it once."""
    phi = np.pi * np.arange(1, lat) / lat
    theta = 2 * np.pi * np.arange(lon) / lon
    ring = np.stack((np.sin(phi)[:, None] * np.cos(theta), np.sin(phi)[:, None] * np.sin(theta),
                     np.broadcast_to(-np.cos(phi)[:, None], (lat - 1, lon))), axis=2)
    d = np.concatenate(([[0.0, 0.0, -1.0]], ring.reshape(-1, 3), [[0.0, 0.0, 1.0]]))
    a, b, c = bumps
    r = 1.0 + 0.25 * np.sin(a * d[:, 0]) * np.cos(b * d[:, 1]) + 0.1 * np.sin(c * d[:, 2])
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
    star = importlib.import_module(f"{ADDON}.morph_addon.morphing.star")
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


def _nonstar():
    if REPO not in sys.path:
        sys.path.insert(0, REPO)
    return importlib.import_module("tests.core.nonstar_meshes")


def _timed(row, call):
    start = time.perf_counter()
    try:
        result = call()
    except ValueError as exc:
        row.update(seconds=time.perf_counter() - start, error=str(exc), met=False)
        return None
    row["seconds"] = time.perf_counter() - start
    return result


def star_morph_pair():
    """Star-shaped correspondence of a ~100k-vertex pair of bumpy spheres, as Morph Objects
    runs it (``correspond(method="star")`` with its default resolution, 4 subdivisions)."""
    morphing = importlib.import_module(f"{ADDON}.morph_addon.morphing")
    va, fa = bumpy_sphere(224, 448, (5, 4, 13))
    vb, fb = bumpy_sphere(224, 448, (3, 6, 7))
    row = {"what": "star-shaped Morph Objects, bumpy-sphere pair", "vertices": int(len(va)),
           "target_s": ONCE_TARGETS_S["star"]}
    out = _timed(row, lambda: morphing.correspond(va, fa, vb, fb, method="star",
                                                  subdivisions=4))
    if out is not None:
        row["common_vertices"] = int(len(out[0]))
        row["met"] = bool(row["seconds"] <= row["target_s"])
    return row


def sphere_mapping():
    """``sphere_map`` of a ~100k-vertex non-star-shaped helix tube (one run, seconds) and
    the fold-overs of its result."""
    morphing = importlib.import_module(f"{ADDON}.morph_addon.morphing")
    v, f = _nonstar().helix(seg=64, rings=1545, cap_rings=16)
    row = {"what": "sphere_map, helix tube (not star-shaped)", "vertices": int(len(v)),
           "target_s": ONCE_TARGETS_S["sphere_map"]}
    s = _timed(row, lambda: morphing.sphere_map(v, f))
    if s is not None:
        row["fold_overs"] = int(morphing.fold_overs(s, f))
        row["met"] = bool(row["seconds"] <= row["target_s"] and row["fold_overs"] == 0)
    return row


def sphere_morph_pair():
    """Sphere-mapped correspondence of a ~100k-vertex non-star-shaped pair (helix tube and
    bent tube): ``correspond(method="sphere")``, both maps and the common mesh its default
    (``topology="auto"``) picks: the resampled mesh at this size."""
    morphing = importlib.import_module(f"{ADDON}.morph_addon.morphing")
    va, fa = _nonstar().helix(seg=64, rings=1545, cap_rings=16)
    vb, fb = _nonstar().bent_tube(seg=64, rings=1545, cap_rings=16)
    row = {"what": "sphere-mapped morph, helix tube and bent tube", "vertices": int(len(va)),
           "target_s": ONCE_TARGETS_S["sphere_morph"]}
    out = _timed(row, lambda: morphing.correspond(va, fa, vb, fb, method="sphere"))
    if out is not None:
        row["common_vertices"] = int(len(out[0]))
        row["met"] = bool(row["seconds"] <= row["target_s"])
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


def wanted(name, only):
    return not only or any(word in name.lower() for word in only)


def load_now():
    try:
        return os.getloadavg()
    except (OSError, AttributeError):
        return (float("nan"),) * 3


def machine():
    cpus = os.cpu_count() or 1
    info = {"machine": f"{platform.machine()}, {cpus} cores, {platform.system()}",
            "blender": bpy.app.version_string, "python": platform.python_version(),
            "numpy": np.__version__}
    try:
        blas = np.show_config(mode="dicts").get("Build Dependencies", {}).get("blas", {})
        info["blas"] = f"{blas.get('name', '?')} {blas.get('version', '')}".strip()
    except (TypeError, AttributeError):
        info["blas"] = "unknown"
    try:
        info["morph threads"] = addon("morph_addon.parallel").thread_count()
    except KeyError:
        pass
    return info


def free_cores(load):
    return max(0.0, (os.cpu_count() or 1) - load)


def _mark(met):
    return "met" if met else "**not met**"


def _spread(values, fmt="{:.2f}"):
    return (fmt.format(statistics.median(values)) + " (" + fmt.format(min(values)) + " - "
            + fmt.format(max(values)) + ")")


def read_baseline(path):
    try:
        with open(path, encoding="utf-8") as fh:
            data = json.load(fh)
    except (OSError, ValueError):
        return {}
    return {(r["case"], r["vertices"]): r for r in data.get("rows", []) if "case" in r}


def meets(kind, value, limit):
    """Whether ``value`` meets a target of ``kind`` (see TARGETS): at least ``limit`` for a
    multiply-add rate, at most ``limit`` for the others."""
    return value >= limit if kind == "macs" else value <= limit


def row_for(label, native_label, build, size, count, res, extra, baseline):
    """One table row from the rounds' medians ``res``, checked against its target."""
    kind, limit = TARGETS.get(label, ("ratio", 1.5))
    targeted = size >= TARGET_MIN_SIZE_K
    morph, native = res["morph"], res["native"]
    row = {"case": label, "native": native_label, "size_k": size, "vertices": count,
           "morph_split": res["split"],
           "kind": kind, "morph_ms": statistics.median(morph),
           "native_ms": statistics.median(native), "morph_rounds_ms": morph,
           "native_rounds_ms": native, "load": load_now()[0],
           "target": limit if targeted else None}
    if res.get("floor"):
        row["floor_ms"] = statistics.median(res["floor"])
        row["floor_rounds_ms"] = res["floor"]
    ratios = [m / n for m, n in zip(morph, native)]
    row["ratio"], row["ratio_min"], row["ratio_max"] = (statistics.median(ratios), min(ratios),
                                                        max(ratios))
    row["ratios"] = ratios
    if kind == "cost":
        costs = [m - n for m, n in zip(morph, native)]
        row["addon_cost_ms"] = statistics.median(costs)
        row["cost_min"], row["cost_max"] = min(costs), max(costs)
        value = row["addon_cost_ms"]
    elif kind == "macs":
        points = build.points ** 3
        rate, block = gemm_macs_per_s(count, points)
        macs = [count * points * 3 / (m / 1000.0) for m in morph]
        row.update(points=points, morph_macs_per_s=statistics.median(macs),
                   gemm_macs_per_s=rate, gemm_block_rows=block,
                   macs_fraction=statistics.median(macs) / rate,
                   macs_fraction_min=min(macs) / rate, macs_fraction_max=max(macs) / rate)
        value = row["macs_fraction"]
    elif kind == "held":
        row["ns_per_vertex"] = row["morph_ms"] * 1e6 / count
        base = baseline.get((label, count))
        row["baseline_ms"] = None if base is None else base["morph_ms"]
        value = None if base is None else row["morph_ms"] / base["morph_ms"]
    else:
        value = row["ratio"]
    row["value"] = value
    row["met"] = bool(meets(kind, value, limit)) if targeted and value is not None else None
    row.update(extra)
    return row


def describe(row):
    """The printed / tabled 'result' and 'target' cells of a row."""
    kind, limit = TARGETS.get(row["case"], ("ratio", 1.5))
    spread = f"{row['ratio']:.2f} ({row['ratio_min']:.2f} - {row['ratio_max']:.2f})"
    if kind == "cost":
        result = (f"add-on cost {row['addon_cost_ms']:.3f} ms ({row['cost_min']:.3f} - "
                  f"{row['cost_max']:.3f})")
        goal = f"add-on cost <= {limit:g} ms"
    elif kind == "macs":
        result = (f"{row['morph_macs_per_s'] / 1e9:.2f} G mult-adds/s = "
                  f"{row['macs_fraction']:.2f} ({row['macs_fraction_min']:.2f} - "
                  f"{row['macs_fraction_max']:.2f}) of GEMM's {row['gemm_macs_per_s'] / 1e9:.1f} G/s; "
                  f"ratio {spread}")
        goal = f">= {limit:g} x GEMM"
    elif kind == "held":
        result = f"{row['ns_per_vertex']:.1f} ns/vertex"
        if row["baseline_ms"] is not None:
            result += f", {row['value']:.2f} x baseline {row['baseline_ms']:.2f} ms"
        else:
            result += " (no baseline row: recorded as the baseline)"
        goal = f"<= {limit:g} x baseline"
    else:
        result = spread
        goal = f"<= {limit:g}"
    if row["target"] is None:
        return result, "(no target at this size)"
    if row["met"] is None:
        return result, f"{goal}: baseline recorded"
    return result, f"{goal}: {_mark(row['met'])}"


def least_cost(out_floor, copy_ms, native, limit, morph_ms):
    """The sentence on the least a frame of a deformation can cost on Morph's route: the
    output floor and one copy of the ``(N, 3)`` points (any deformation reads every point
    and writes every result at least once; numpy's copy is that traffic at its fastest),
    against the target ``limit`` x ``native``, and how far Morph's frame (``morph_ms``, the
    row's median) is above the target (none when a row decided on its rounds' median ratio
    is not above it in these medians)."""
    least = out_floor + copy_ms
    head = (f"The least a frame can cost on this route, the output floor and one copy of "
            f"the (N, 3) points ({copy_ms:.2f} ms, the least memory traffic of any "
            f"deformation), is {least:.2f} ms = {least / native:.2f} x native")
    if least > limit * native:
        return head + ": the target is out of reach on this route, whatever the maths."
    return (head + f": the target ({limit * native:.2f} ms) is not out of reach by this "
            f"measure; Morph's frame is {max(0.0, morph_ms - limit * native):.2f} ms above it.")


def limits_notes(rows, floor):
    """What limits each row that misses its target, from the row's own measured split of
    Morph's frame (deformers / rest of the handler / Blender) next to the native time."""
    notes = []
    for r in rows:
        if r.get("met") is not False or "morph_split" not in r:
            continue
        sp, native = r["morph_split"], r["native_ms"]
        kind, limit = TARGETS.get(r["case"], ("ratio", 1.5))
        line = (f"- {r['case']}, {r['vertices']:,} vertices: Morph's frame "
                f"{sp['frame_ms']:.2f} ms = deformers {sp['deformers_ms']:.2f} + rest of the "
                f"handler {sp['handler_rest_ms']:.2f} + Blender {sp['blender_ms']:.2f}; native "
                f"{native:.2f} ms.")
        if kind == "ratio":
            budget = limit * native - sp["blender_ms"] - sp["handler_rest_ms"]
            line += (f" Blender's part of Morph's frame alone is {sp['blender_ms'] / native:.2f}"
                     f" x the native frame; under the target {limit:g} x native the deformers "
                     f"would have {budget:.2f} ms (they take {sp['deformers_ms']:.2f}).")
            out_floor = r.get("floor_ms")
            where = "measured in this row's rounds, on a copy of its mesh"
            if out_floor is None:
                out_floor = floor.get(r["size_k"], floor.get(str(r["size_k"])))
                where = "measured once, on a grid of this size"
            if out_floor is not None:
                line += (f" The output floor (live key written, no maths; {where}): "
                         f"{out_floor:.2f} ms = {out_floor / native:.2f} x native")
                if out_floor > limit * native:
                    line += (": the target is below the floor of the output route (writing "
                             "the live shape key and Blender evaluating the mesh with it), "
                             "whatever the maths cost.")
                else:
                    line += "."
                    passes = r.get("pass_ms")
                    if passes:
                        line += " " + least_cost(out_floor, passes["copy"], native, limit,
                                                 r["morph_ms"])
        if "core_ms" in sp:
            line += (f" Of the deformers' time the numpy core's calls (validation and maths) "
                     f"take {sp['core_ms']:.2f} ms, the add-on's Python around them "
                     f"{sp['deformers_ms'] - sp['core_ms']:.2f}.")
        passes = r.get("pass_ms")
        if passes and r["case"] in ("Taper", "Twist", "Bend"):
            line += (f" numpy's rate for one pass over the rows at this size: a strided "
                     f"column of the (N, 3) array {passes['column']:.2f} ms, a contiguous "
                     f"float array of N {passes['contiguous']:.2f} ms, the whole (N, 3) array "
                     f"copied {passes['copy']:.2f} ms; the core's time is "
                     f"{sp.get('core_ms', sp['deformers_ms']) / passes['column']:.1f} strided "
                     f"column passes.")
        prof = r.get("kernel_profile")
        if prof:
            line += (f" Profile of the core's sum alone at this size (random points, "
                     f"{prof['points']}^3, every point displaced): {prof['deform']:.2f} ms on "
                     f"{prof['threads']} threads, {prof['deform_1']:.2f} ms on one, of which "
                     f"its matrix products ({prof['products_macs_per_vertex']} of its "
                     f"{prof['macs_per_vertex']} multiply-adds per vertex) take "
                     f"{prof['products_1']:.2f} ms at {prof['products_gmacs']:.1f} G "
                     f"mult-adds/s, numpy's rate for products of that shape on one thread; "
                     + ("the third axis and the sum into the points (the binding keeps "
                        "the outer products of two axes' tables) "
                        if prof.get("paired") else
                        "the outer products, the third axis and the sum into the points ")
                     + f"the other {prof['deform_1'] - prof['products_1']:.2f} ms.")
        notes.append(line)
    return notes


def run_summary(data):
    """What :func:`across_runs` needs of one run's benchmarks.json data: its start, its
    length and, per row, the case, vertices, size, kind, value, ratio and target."""
    keep = ("case", "vertices", "size_k", "kind", "value", "ratio", "target")
    return {"started_utc": data.get("started_utc"),
            "minutes": data.get("load", {}).get("minutes"),
            "rows": [{k: r.get(k) for k in keep} for r in data.get("rows", ())]}


def across_runs(runs):
    """Rows seen in every one of ``runs`` (:func:`run_summary` dicts, the last one the
    current run) with at least two runs: ``(case, vertices, kind, values per run, median,
    target, met, size_k)``, the target checked on the median of the runs' values (each a run's
    median over its rounds), size in thousands); None values (no baseline) leave a row
    out."""
    if len(runs) < 2:
        return []
    tables = [{(r["case"], r["vertices"]): r for r in run["rows"]} for run in runs]
    out = []
    for key, last in tables[-1].items():
        rows = [t.get(key) for t in tables]
        if any(r is None or r.get("value") is None for r in rows):
            continue
        values = [r["value"] for r in rows]
        med = statistics.median(values)
        target = last.get("target")
        met = None if target is None else meets(last["kind"], med, target)
        out.append((key[0], key[1], last["kind"], values, med, target, met,
                    last.get("size_k")))
    return out


def render(data, out):
    """Write benchmarks.md from the data benchmarks.json holds (``--render`` re-renders a
    saved run without measuring)."""
    info, load, rows = data["machine"], data["load"], data["rows"]
    cpus, sizes = load["cpu_count"], data["sizes"]
    load_start, load_end = load["start"], load["end"]
    hops = {int(k): v for k, v in data["hop_distance_ms"].items()}
    floor = {int(k): v for k, v in data["output_path_ms"].items()}
    ray, once, extras = data["ray_sampling"], data["once"], data["extras"]
    rounds, frames, ray_runs = data["rounds"], data["frames"], data["ray_runs"]
    lines = ["# Benchmarks", "",
             "Made by `python dev.py bench`; absolute times are this machine's, the ratio "
             "(Morph / Blender native, in one process) is what counts.", "",
             "Machine: " + "; ".join(f"{k} {v}" for k, v in info.items()), "",
             f"Load (1, 5, 15 min averages): {', '.join(f'{x:.2f}' for x in load_start)} at "
             f"the start, {', '.join(f'{x:.2f}' for x in load_end)} at the end, on {cpus} "
             f"cores: about {load['free_cores_start']:.1f} and {load['free_cores_end']:.1f} "
             f"free cores (cpu count - 1-minute load; the machine is shared). The run took "
             f"{load['minutes']:.1f} minutes.", ""]
    if rows:
        lines += [f"End to end per frame (`frame_set` until the evaluated mesh is available). "
                  f"{rounds} rounds alternate Morph, native and the output floor (a copy of "
                  f"the row's mesh whose live key is written with no maths), each the median of "
                  f"{frames} frames after a warm-up (fewer for the 17^3 lattice); Morph "
                  f"and native are the medians of the rounds, the ratio is the median (min - "
                  f"max) of the rounds' ratios, and targets (at {TARGET_MIN_SIZE_K}k vertices "
                  f"and more) are checked on the median. The split of Morph's frames (medians "
                  f"over all its measured frames): the deformers (`live._apply`: the maths and "
                  f"the Python around each deformer), the rest of Morph's frame handler "
                  f"(reading, signature, writing the live key with `foreach_set`) and Blender "
                  f"(the rest of `frame_set`: animation, depsgraph, evaluating the mesh with "
                  f"the live key). The load column is the 1-minute load average after the "
                  f"row.", "",
                  "| case | Blender native | vertices | Morph (ms) | native (ms) | result "
                  "| target | Morph's frame: deformers / rest of handler / Blender (ms) "
                  "| load |",
                  "| --- | --- | ---: | ---: | ---: | --- | --- | --- | ---: |"]
        for r in rows:
            result, goal = describe(r)
            sp = r["morph_split"]
            lines.append(f"| {r['case']} | {r['native']} | {r['vertices']:,} | "
                         f"{r['morph_ms']:.2f} | {r['native_ms']:.2f} | {result} | {goal} | "
                         f"{sp['deformers_ms']:.2f} / {sp['handler_rest_ms']:.2f} / "
                         f"{sp['blender_ms']:.2f} | {r['load']:.1f} |")
        lines += ["", "Targets met per size:", ""]
        for size in sizes:
            if size < TARGET_MIN_SIZE_K:
                continue
            mine = [r for r in rows if r["size_k"] == size and r["met"] is not None]
            if not mine:
                continue
            missed = [r["case"] for r in mine if not r["met"]]
            lines.append(f"- {mine[0]['vertices']:,} vertices: {len(mine) - len(missed)} of "
                         f"{len(mine)}" + (f" (not met: {', '.join(missed)})" if missed else ""))
    if any(r.get("kind") == "macs" for r in rows):
        lines += ["", "Multiply-adds: `N x points x 3` per frame over Morph's whole frame "
                  "(end to end), next to one numpy float32 GEMM `(N, points) @ (points, 3)` "
                  "(in row blocks of at most 256 MB), measured right after the row in the "
                  "same process and under the same load (numpy's BLAS uses its own threads; "
                  "on a saturated machine its rate drops the most)."]
    if load["free_cores_start"] < 1.0:
        # (the load at the end counts the run's own threads: only the start says whether
        # other processes shared the machine)
        lines += ["", f"**The machine had no free core when this run started** (load "
                  f"{load_start[0]:.1f} on {cpus} cores): every process waited for a core, "
                  f"Blender's threaded modifiers and evaluation as much as Morph's two "
                  f"threads (`morph_addon.parallel`), so absolute times are many times an "
                  f"idle machine's and the ratios move from round to round (see the "
                  f"min - max)."]
    notes = limits_notes(rows, floor)
    if notes:
        lines += ["", "What limits the rows not met (measured in this run):", ""] + notes
    earlier = data.get("earlier_runs") or []
    combined = across_runs(earlier + [run_summary(data)])
    if combined:
        starts = [run.get("started_utc") or "?" for run in earlier] + [
            data.get("started_utc") or "?"]
        lines += ["", f"Across runs: this run and {len(earlier)} earlier one"
                  f"{'s' if len(earlier) != 1 else ''} given with `--also` (started "
                  f"{', '.join(starts)} UTC). Each value is a run's median over its "
                  f"rounds (the ratio; for the multiply-add rows the fraction of GEMM's rate, "
                  f"for the 2D rows the time against the baseline, for the idle row the "
                  f"add-on's cost in ms); the target is checked on the median of the runs. "
                  f"On a shared virtual machine one run's medians move with the machine's "
                  f"state (free cores, clock): this is the figure to decide a row near its "
                  f"line with.", "",
                  "| case | vertices | per run | median of runs | target |",
                  "| --- | ---: | --- | ---: | --- |"]
        for case, vertices, kind, values, med, target, met, _size in combined:
            fmt = "{:.3f}" if kind == "cost" else "{:.2f}"
            goal = "(no target at this size)"
            if target is not None:
                sign = ">=" if kind == "macs" else "<="
                goal = f"{sign} {target:g}: {_mark(met)}"
            lines.append(f"| {case} | {vertices:,} | {' / '.join(fmt.format(v) for v in values)}"
                         f" | {med:.3f} | {goal} |")
        lines.append("")
        for size in sizes:
            mine = [c for c in combined if c[7] == size and c[5] is not None]
            if mine:
                missed = [c[0] for c in mine if not c[6]]
                lines.append(f"- Across runs, {mine[0][1]:,} vertices: {len(mine) - len(missed)}"
                             f" of {len(mine)} targets met on the median of the runs"
                             + (f" (not met: {', '.join(missed)})" if missed else ""))
    if ray or once:
        lines += ["", "Measured once:", "",
                  "| measurement | Morph | reference | result | target |",
                  "| --- | ---: | ---: | --- | --- |"]
    if ray:
        lines.append(
            f"| ray sampling, {ray['rays']:,} rays vs {ray['triangles']:,} triangles "
            f"(`ray_mesh_hits`) | {ray['morph_ms']:.1f} ms | BVHTree build "
            f"{ray['bvh_build_ms']:.1f} ms + ray_cast {ray['bvh_cast_ms']:.1f} ms | ratio "
            f"{ray['ratio_build_cast']:.2f} vs build + cast ({ray['ratio_cast']:.2f} vs cast "
            f"only); max abs difference {ray['max_abs_diff']:.2g} | <= {RAY_TARGET:g} x "
            f"build + cast: {_mark(ray['met'])} |")
    for row in once:
        if "error" in row:
            result = f"failed: {row['error']}"
        elif "fold_overs" in row:
            result = f"{row['fold_overs']} fold-overs"
        else:
            result = f"{row.get('common_vertices', 0):,} common vertices"
        extra = ", 0 fold-overs" if "fold_overs" in row or "sphere_map" in row["what"] else ""
        lines.append(f"| {row['what']}, {row['vertices']:,} vertices | "
                     f"{row.get('seconds', 0):.2f} s | | {result} | <= {row['target_s']:g} s"
                     f"{extra}: {_mark(row['met'])} |")
    if ray:
        lines += ["", f"Ray sampling: {ray['rays']:,} directions (level-6 icosphere, as "
                  "star-shaped morphing uses) from the centre of a bumpy UV sphere, "
                  f"star-shaped from it ({'checked' if ray['star_shaped'] else 'NOT'} with "
                  "`is_star_shaped`); medians of "
                  f"{ray_runs} runs. Morph's time includes building its bucket grid, so "
                  "the fair comparison, which the target uses, is against BVHTree's build + "
                  "ray_cast (the Python loop over the rays is part of using BVHTree from a "
                  "script; the mesh is handed to it as prepared lists). BVHTree returns the "
                  "nearest hit and `ray_mesh_hits` the farthest; from the kernel of a "
                  "star-shaped mesh there is one hit per ray, so they agree, to BVHTree's "
                  "single precision."]
    lines += ["", "Other figures:", ""]
    for key, value in extras.items():
        lines.append(f"- {key}: {value:.1f}")
    for size, ms in hops.items():
        lines.append(f"- Hop-distance rebind (warp seeds), {size}k-vertex grid: {ms:.1f} ms")
    for size, ms in floor.items():
        lines.append(f"- Output floor, {size}k-vertex grid: {ms:.2f} ms per frame")
    lines.append(f"- Peak resident memory of the benchmark process: {info['peak RSS']}")
    if floor:
        lines += ["", "The output floor is the time to write the live shape key and have Blender "
                  "re-evaluate the mesh, with no deformation maths at all (measured above, per "
                  "size, in the same process). Python add-ons cannot register modifiers, so "
                  "every Morph deformer pays it; next to the cheapest native modifiers (Simple "
                  "Deform, Warp) it is a large part of their whole time. See "
                  "`bench/output_probe.py` for the split of a frame."]
    with open(os.path.join(out, "benchmarks.md"), "w") as fh:
        fh.write("\n".join(lines) + "\n")


def frames_for(build, frames):
    """(measured frames, warm-up frames) per round: fewer for the lattices with many points
    (up to seconds per frame)."""
    points = getattr(build, "points", 0)
    if points >= 17:
        return max(2, frames // 3), 1
    if points >= 8:
        return max(3, frames // 2), 1
    return frames, 2


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--sizes", default="262,1048",
                        help="mesh sizes in thousands of vertices, e.g. 16,262,1048")
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--frames", type=int, default=7)
    parser.add_argument("--ray-runs", type=int, default=5,
                        help="runs of the ray sampling measurement (median)")
    parser.add_argument("--only", default="",
                        help="comma-separated words: only cases whose names contain one "
                             "(e.g. ffd,twist,ray,star,sphere)")
    parser.add_argument("--out", default=os.path.join(REPO, "docs"))
    parser.add_argument("--big-lattice-sizes", default=None,
                        help="sizes for the 17x17x17 lattice row (default: --sizes); at 1M "
                             "vertices it takes seconds per frame")
    parser.add_argument("--render", default=None,
                        help="re-write benchmarks.md in --out from this benchmarks.json "
                             "(no measuring)")
    parser.add_argument("--also", default="",
                        help="comma-separated benchmarks.json files of earlier runs of the "
                             "same code: benchmarks.md adds each row's value across them and "
                             "this run, the target checked on the median of the runs")
    parser.add_argument("--baseline", default=None,
                        help="benchmarks.json to compare the 2D grid and polyline rows with "
                             "(default: the one in --out, read before it is overwritten)")
    argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else sys.argv[1:]
    args = parser.parse_args(argv)
    if args.render:
        with open(args.render, encoding="utf-8") as fh:
            render(json.load(fh), args.out)
        return
    sizes = [int(s) for s in args.sizes.split(",")]
    only = [w.strip().lower() for w in args.only.split(",") if w.strip()]
    baseline = read_baseline(args.baseline or os.path.join(args.out, "benchmarks.json"))
    earlier = []
    for path in (p for p in args.also.split(",") if p.strip()):
        with open(path.strip(), encoding="utf-8") as fh:
            earlier.append(run_summary(json.load(fh)))
    install()
    load_start = load_now()
    started = time.time()
    started_utc = time.strftime("%Y-%m-%d %H:%M", time.gmtime(started))
    rows, extras = [], {}
    for label, native_label, build in CASES:
        if not wanted(label, only):
            continue
        frames, warmup = frames_for(build, args.frames)
        case_sizes = sizes
        if getattr(build, "points", 0) >= 17 and args.big_lattice_sizes:
            case_sizes = [int(s) for s in args.big_lattice_sizes.split(",")]
        for size in case_sizes:
            side = int(round((size * 1024) ** 0.5))
            count, res, extra = measure(build, side, args.rounds, frames, warmup)
            for key, value in extra.items():
                extras[f"{label}: {key}"] = value
            row = row_for(label, native_label, build, size, count, res, extra, baseline)
            if row.get("met") is False and label.startswith("FFD 4x4x4"):
                row["kernel_profile"] = ffd_kernel_profile(count)
            if row.get("met") is False and TARGETS.get(label, ("",))[0] == "ratio":
                row["pass_ms"] = pass_ms(count)
            rows.append(row)
            result, goal = describe(row)
            print(f"{label:50s} {count:>9,} vertices: Morph {row['morph_ms']:9.2f} ms, "
                  f"{native_label} {row['native_ms']:9.2f} ms, {result} [{goal}] "
                  f"(load {row['load']:.2f})", flush=True)
    grids = bool(rows)
    hops = ({size: hop_rebind_ms(int(round((size * 1024) ** 0.5))) for size in sizes}
            if grids and wanted("warp", only) else {})
    floor = ({size: output_path_ms(int(round((size * 1024) ** 0.5))) for size in sizes}
             if grids else {})
    ray = ray_sampling(args.ray_runs) if wanted("ray sampling", only) else None
    if ray:
        print(f"Ray sampling {ray['rays']:,} rays x {ray['triangles']:,} triangles: Morph "
              f"{ray['morph_ms']:.1f} ms, BVHTree build {ray['bvh_build_ms']:.1f} ms + "
              f"ray_cast {ray['bvh_cast_ms']:.1f} ms, ratio {ray['ratio_build_cast']:.2f} "
              f"(cast only {ray['ratio_cast']:.2f}), max |diff| {ray['max_abs_diff']:.2g}",
              flush=True)
    once = []
    for word, measure_once in (("star morph", star_morph_pair),
                               ("sphere mapping", sphere_mapping),
                               ("sphere morph", sphere_morph_pair)):
        if wanted(word, only):
            row = measure_once()
            once.append(row)
            print(f"{row['what']}, {row['vertices']:,} vertices: {row.get('seconds', 0):.2f} s"
                  + (f" (error: {row['error']})" if "error" in row else "")
                  + (f", fold-overs {row['fold_overs']}" if "fold_overs" in row else ""),
                  flush=True)
    load_end = load_now()
    info = machine()
    info["peak RSS"] = f"{peak_rss_mb():.0f} MB"
    cpus = os.cpu_count() or 1
    load = {"start": list(load_start), "end": list(load_end), "cpu_count": cpus,
            "free_cores_start": free_cores(load_start[0]),
            "free_cores_end": free_cores(load_end[0]),
            "minutes": (time.time() - started) / 60.0}
    os.makedirs(args.out, exist_ok=True)
    with open(os.path.join(args.out, "benchmarks.json"), "w") as fh:
        data = {"machine": info, "load": load, "rounds": args.rounds, "frames": args.frames,
                "sizes": sizes, "ray_runs": args.ray_runs,
                "targets": {"per_case": TARGETS, "min_size_k": TARGET_MIN_SIZE_K,
                            "ray": RAY_TARGET, "once_s": ONCE_TARGETS_S},
                "rows": rows, "hop_distance_ms": hops, "output_path_ms": floor,
                "ray_sampling": ray, "once": once, "extras": extras,
                "started_utc": started_utc, "earlier_runs": earlier}
        json.dump(data, fh, indent=2)
    render(data, args.out)
    print(f"Wrote {os.path.join(args.out, 'benchmarks.md')}")


if __name__ == "__main__":
    main()
    sys.stdout.flush()
    os._exit(0)   # the bpy module can crash at interpreter exit (see tests/run.py)
