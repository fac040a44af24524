# SPDX-License-Identifier: GPL-3.0-or-later
"""Probe: where the per-frame time of Morph's live output goes (bpy 5.3), measured.

Morph writes each stack's result into its live shape key from ``frame_change_post``
(``operators/live.py``), and Blender then evaluates the mesh again. This script measures
that path next to Blender's own modifiers on the bench's grids (``bench/bench.py``'s
builders, same process, sides alternating) and prints figures; it changes nothing.

Sections (``--only`` words, default all):

- ``count``: mesh evaluations per ``frame_set`` with an animated deformer (and in the
  idle case, a stack with nothing animated). A marker ID property is put on the evaluated
  mesh; Blender drops it when it evaluates the mesh again, so checking it in a
  ``frame_change_post`` handler that runs before Morph's (the frame's first evaluation,
  "pass 0") and after ``frame_set`` (the re-evaluation of what the handlers tagged,
  "pass 1") counts both passes. ``depsgraph.updates`` of pass 0 is shown too.
- ``split``: the cost of Morph's own handler per frame, split by wrapping the functions of
  ``operators.live`` it calls (rest/keys, signature, kind maths, write), and the rest of
  ``frame_set`` (Blender's evaluation).
- ``floor``: Blender's re-evaluation of a 262k grid by what triggers it (a shape-key write
  with the tags Morph used to add, without them, tags alone, no shape keys, more keys),
  writing in ``frame_change_pre`` instead of ``_post``, and the native modifier.
- ``alt``: other output paths: the live key written into the depsgraph's evaluated copy
  (is it kept?), and Geometry Nodes Set Position modifiers reading the offsets from an
  attribute of the object's mesh or from a separate helper mesh.
- ``scene``: the frame handler next to 2000 other objects (its scan of the scene).
- ``maths``: the core deform functions alone: time, share of the input/output checks,
  and the same call split over two threads.
- ``profile``: cProfile of Morph's frame handler per case (taper, twist, bend, warp, FFD
  4x4x4 with every point keyframed, the 3-deformer stack): the functions with the most own
  time per frame.
- ``ratios``: Morph / native for taper, twist, bend and warp, timed as ``bench.measure``
  does, with Morph's write as it is and as it was before (the Mesh tagged too),
  alternating in one process.

Run with the add-on installed from a freshly built zip: ``SCRIPT=bench/output_probe.py
/tmp/quick.sh 53`` (options in the environment: ``PROBE_ONLY=count,floor``,
``PROBE_SIDE=512`` (grid side: 512 -> 262,144 vertices), ``PROBE_ROUNDS=9``), or like
bench.py: ``MORPH_ZIP=dist/morph.zip python bench/output_probe.py -- --only floor``.
Timings are medians over all measured frames with quartiles and 10th percentile; the
machine's noise matters, so compare figures measured in one run.
"""

import argparse
import importlib.util
import os
import statistics
import sys
import time

import bpy
import numpy as np

_HERE = globals().get("__file__")
REPO = (os.path.dirname(os.path.dirname(os.path.abspath(_HERE))) if _HERE
        else os.environ.get("MORPH_REPO", os.getcwd()))


def _load_bench():
    spec = importlib.util.spec_from_file_location("morph_bench",
                                                  os.path.join(REPO, "bench", "bench.py"))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


bench = _load_bench()

CASES = {
    "taper": bench.case_global('TAPER', 'TAPER', [0.0, 0.5], "start_scale"),
    "twist": bench.case_global('TWIST', 'TWIST', [0.0, 2.0], "twist_factor"),
    "bend": bench.case_global('BEND', 'BEND', [0.0, 0.8], "bend_rate"),
    "warp": bench.case_warp,
    "ffd64": bench.case_ffd_all(4),
    "ffd64sphere": bench.case_ffd_all(4, "sphere"),
    "stack3": bench.case_stack3,
}
PROFILE_CASES = ("taper", "twist", "bend", "warp", "ffd64", "stack3")


def live():
    return bench.addon("operators.live")


def handlers():
    return bench.addon("operators.handlers")


def spread(values):
    """'median [q1 - q3] p10' of per-frame figures in ms (on a shared machine the 10th
    percentile is the least disturbed figure)."""
    p10, q1, q3 = np.percentile(values, [10, 25, 75])
    return f"{statistics.median(values):6.3f} [{q1:6.3f} - {q3:6.3f}] p10 {p10:6.3f}"


def fresh_scene():
    bpy.ops.wm.read_homefile(use_empty=True)
    bench.install()
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = bench.FRAMES
    return scene


def frame_ms(scene, obj, frame, cpu=None):
    """Wall time of one frame change in ms, as bench.time_frames takes it; the process CPU
    time of all threads is appended to ``cpu`` (less disturbed by other processes, but it
    counts Blender's worker threads and their spinning too)."""
    start, start_cpu = time.perf_counter(), time.process_time()
    scene.frame_set(frame)
    obj.evaluated_get(bpy.context.evaluated_depsgraph_get()).data.vertices[0].co
    wall = (time.perf_counter() - start) * 1000.0
    if cpu is not None:
        cpu.append((time.process_time() - start_cpu) * 1000.0)
    return wall


class Frames:
    """Frames 2..51 in a cycle: every frame_set changes the frame (animated values move)."""

    def __init__(self):
        self.i = 0

    def __call__(self):
        self.i += 1
        return 2 + self.i % 50


# -- count -------------------------------------------------------------------------
def count_evaluations(side, frames=6):
    """Per frame_set: did pass 0 / pass 1 evaluate the mesh, for Morph's object (with and
    without its handler) and the native modifier's object."""
    print("\n== count: mesh evaluations per frame_set (marker on the evaluated mesh) ==")
    h = handlers()
    for name in ("taper", "warp", "idle"):
        scene = fresh_scene()
        morph, native = (bench.case_idle if name == "idle" else CASES[name])(side)
        for label, obj, with_handler in (("Morph", morph, True),
                                         ("Morph, its handler removed", morph, False),
                                         ("native", native, True)):
            bench.only_visible((morph, native), obj)
            seen = {}

            def first_post(scene, depsgraph=None, obj=obj, seen=seen):
                ev = obj.evaluated_get(depsgraph)
                seen["pass0"] = ev.data.get("_probe") is None
                seen["updates"] = sorted(
                    (u.id.name, "geometry" if u.is_updated_geometry else "-")
                    for u in depsgraph.updates
                    if getattr(u.id, "original", u.id) in (obj, obj.data, obj.data.shape_keys))
                ev.data["_probe"] = 1

            post = bpy.app.handlers.frame_change_post
            if not with_handler:
                post.remove(h.on_frame_change)
            post.insert(0, first_post)
            counts = []
            try:
                for frame in range(2, 2 + frames + 1):
                    depsgraph = bpy.context.evaluated_depsgraph_get()
                    obj.evaluated_get(depsgraph).data["_probe"] = 1
                    scene.frame_set(frame)
                    depsgraph = bpy.context.evaluated_depsgraph_get()
                    pass1 = obj.evaluated_get(depsgraph).data.get("_probe") is None
                    if frame > 2:       # the first frame after building is not typical
                        counts.append((int(seen["pass0"]), int(pass1)))
            finally:
                post.remove(first_post)
                if not with_handler:
                    post.append(h.on_frame_change)
            per_frame = sorted({a + b for a, b in counts})
            print(f"{name:6s} {label:28s} evaluations per frame {per_frame} "
                  f"(pass 0, pass 1 per frame: {sorted(set(counts))}); pass-0 updates of "
                  f"the object/mesh/key: {seen['updates']}")


# -- split -------------------------------------------------------------------------
class Timer:
    def __init__(self):
        self.ms = {}

    def wrap(self, module, name, label=None):
        func = getattr(module, name)
        label = label or name
        self.ms.setdefault(label, [])

        def timed(*args, **kwargs):
            start = time.perf_counter()
            try:
                return func(*args, **kwargs)
            finally:
                self.ms[label][-1] += (time.perf_counter() - start) * 1000.0

        setattr(module, name, timed)
        return func

    def new_frame(self):
        for values in self.ms.values():
            values.append(0.0)


def handler_split(side, rounds, per_round=7):
    """Morph's handler and the rest of frame_set, per frame, at ``side`` x ``side``."""
    print(f"\n== split: Morph's own path per frame ({side * side:,} vertices), ms: median "
          f"[quartiles] p10 over {rounds * per_round} frames ==")
    lv = live()
    kinds = bench.addon("operators.kinds")
    h = handlers()
    for name in ("taper", "twist", "bend", "warp"):
        scene = fresh_scene()
        morph, native = CASES[name](side)
        bench.only_visible((morph, native), morph)
        kind = kinds.KINDS[morph.morph.deformers[0].kind]
        timer = Timer()
        originals = [(lv, n, timer.wrap(lv, n)) for n in
                     ("user_key_state", "read_rest", "_signature", "_apply", "_write",
                      "_evaluate")]
        originals.append((kind, "deform", timer.wrap(kind, "deform", "kind.deform")))
        post = bpy.app.handlers.frame_change_post
        index = post.index(h.on_frame_change)
        original_handler = post[index]
        timer.ms["handler"] = []

        def handler(scene, depsgraph=None):
            start = time.perf_counter()
            original_handler(scene, depsgraph)
            timer.ms["handler"][-1] += (time.perf_counter() - start) * 1000.0

        post[index] = handler
        frames = Frames()
        totals, cpu, per = [], [], {k: [] for k in timer.ms}
        try:
            for _ in range(3):
                timer.new_frame()
                frame_ms(scene, morph, frames())
            for _ in range(rounds * per_round):
                timer.new_frame()
                totals.append(frame_ms(scene, morph, frames(), cpu))
                for k, v in timer.ms.items():
                    per[k].append(v[-1])
        finally:
            post[index] = original_handler
            for module, n, func in originals:
                setattr(module, n, func)
        rest = [t - hd for t, hd in zip(totals, per["handler"])]
        maths = per["kind.deform"]
        apply_rest = [a - m for a, m in zip(per["_apply"], maths)]
        evaluate_other = [e - sum(per[k][i] for k in ("user_key_state", "read_rest",
                                                       "_signature", "_apply", "_write"))
                          for i, e in enumerate(per["_evaluate"])]
        print(f"{name}: frame_set total {spread(totals)} (process CPU median "
              f"{statistics.median(cpu):.3f})")
        print(f"   handler (frame_change_post)      {spread(per['handler'])}")
        print(f"     kind maths (core deform)       {spread(maths)}")
        print(f"     _apply around it (mask, frame) {spread(apply_rest)}")
        print(f"     _write (foreach_set + tags)    {spread(per['_write'])}")
        print(f"     signature                      {spread(per['_signature'])}")
        print(f"     user keys / rest shape         "
              f"{spread([a + b for a, b in zip(per['user_key_state'], per['read_rest'])])}")
        print(f"     rest of _evaluate (status...)  {spread(evaluate_other)}")
        print(f"     handler outside _evaluate      "
              f"{spread([a - b for a, b in zip(per['handler'], per['_evaluate'])])}")
        print(f"   Blender: rest of frame_set       {spread(rest)}")


# -- floor -------------------------------------------------------------------------
def _key_grid(side, name, extra_keys=0, keys=True):
    obj = bench.grid(side, name)
    co = np.empty(len(obj.data.vertices) * 3, dtype=np.float32)
    obj.data.vertices.foreach_get("co", co)
    if not keys:
        return obj, None, co
    obj.shape_key_add(name="Basis")
    for i in range(extra_keys):
        obj.shape_key_add(name=f"User{i}").value = 0.0
    kb = obj.shape_key_add(name="Live")
    kb.value = 1.0
    return obj, kb, co


def floor_split(side, rounds, per_round=7):
    """Blender's share: the same frame change with different things to re-evaluate."""
    print(f"\n== floor: what Blender's re-evaluation costs ({side * side:,} vertices), ms per "
          f"frame_set over {rounds} rounds x {per_round} frames (variants alternating) ==")
    scene = fresh_scene()
    objs = {}
    objs["plain"] = _key_grid(side, "Plain", keys=False)
    objs["keys"] = _key_grid(side, "Keys")
    objs["keys6"] = _key_grid(side, "Keys6", extra_keys=4)
    native = bench.grid(side, "Native")
    bench.simple_deform(native, 'TAPER', [0.0, 0.5])
    lifted = {}

    def data(key):
        obj, kb, co = objs[key]
        if key not in lifted:
            lifted[key] = [co, co.copy()]
            lifted[key][1][2::3] += 0.25
        return lifted[key]

    mode = {"name": None, "i": 0}

    def write(key, tags):
        obj, kb, co = objs[key]
        mode["i"] += 1
        if kb is not None and "write" in tags:
            kb.points.foreach_set("co", data(key)[mode["i"] % 2])
        if "keytag" in tags:
            obj.data.shape_keys.update_tag()
        if "meshtag" in tags:
            obj.data.update_tag()
        if "objtag" in tags:
            obj.update_tag(refresh={'DATA'})

    variants = {   # label -> (object, handler list, what the handler does)
        "no handler work (baseline)": ("keys", None, ()),
        "write + Key and Mesh update_tag (Morph before)": ("keys", "post",
                                                            ("write", "keytag", "meshtag")),
        "write only (foreach_set's own update)": ("keys", "post", ("write",)),
        "write + Key update_tag only": ("keys", "post", ("write", "keytag")),
        "write + Mesh update_tag only": ("keys", "post", ("write", "meshtag")),
        "write + obj.update_tag(DATA)": ("keys", "post", ("write", "objtag")),
        "tags only, data unchanged": ("keys", "post", ("keytag", "meshtag")),
        "write only, 4 more (zero) keys": ("keys6", "post", ("write",)),
        "write only, in frame_change_pre": ("keys", "pre", ("write",)),
        "no shape keys: mesh update_tag only": ("plain", "post", ("meshtag",)),
        "native Simple Deform taper (animated)": ("native", None, ()),
    }

    def handler_post(scene, depsgraph=None):
        if mode["name"] and variants[mode["name"]][1] == "post":
            write(variants[mode["name"]][0], variants[mode["name"]][2])

    def handler_pre(scene, depsgraph=None):
        if mode["name"] and variants[mode["name"]][1] == "pre":
            write(variants[mode["name"]][0], variants[mode["name"]][2])

    # Correctness of each writing variant: does the evaluated mesh follow the write?
    bpy.app.handlers.frame_change_post.append(handler_post)
    bpy.app.handlers.frame_change_pre.append(handler_pre)
    frames = Frames()
    results = {v: [] for v in variants}
    cpu = {v: [] for v in variants}
    try:
        for label, (key, where, tags) in variants.items():
            if "write" not in tags:
                continue
            obj = objs[key][0]
            bench.only_visible([o[0] for o in objs.values()] + [native], obj)
            mode["name"] = label
            zs = []
            for _ in range(2):
                scene.frame_set(frames())
                zs.append(obj.evaluated_get(bpy.context.evaluated_depsgraph_get())
                          .data.vertices[0].co.z)
            print(f"  (check) {label}: evaluated mesh follows the write: "
                  f"{abs(zs[1] - zs[0]) > 0.2}")
        for _ in range(rounds):
            for label, (key, where, tags) in variants.items():
                obj = native if key == "native" else objs[key][0]
                bench.only_visible([o[0] for o in objs.values()] + [native], obj)
                mode["name"] = label
                frame_ms(scene, obj, frames())
                results[label] += [frame_ms(scene, obj, frames(), cpu[label])
                                   for _ in range(per_round)]
    finally:
        mode["name"] = None
        bpy.app.handlers.frame_change_post.remove(handler_post)
        bpy.app.handlers.frame_change_pre.remove(handler_pre)
    print(f"  {'':50s} wall ms: median [quartiles] p10   |  process CPU ms: median")
    for label, values in results.items():
        print(f"  {label:50s} {spread(values)}  |  {statistics.median(cpu[label]):6.3f}")
    # The cost of foreach_set itself (no frame change)
    obj, kb, co = objs["keys"]
    a, b = data("keys")
    times = []
    for i in range(101):
        start = time.perf_counter()
        kb.points.foreach_set("co", a if i % 2 else b)
        times.append((time.perf_counter() - start) * 1000.0)
    print(f"  kb.points.foreach_set alone: {statistics.median(times):.3f} ms")
    return results


# -- alternatives ------------------------------------------------------------------
def _offset_node_group():
    group = bpy.data.node_groups.new("MorphProbeOffset", 'GeometryNodeTree')
    group.interface.new_socket("Geometry", in_out='INPUT', socket_type='NodeSocketGeometry')
    group.interface.new_socket("Geometry", in_out='OUTPUT', socket_type='NodeSocketGeometry')
    nodes, links = group.nodes, group.links
    gin, gout = nodes.new("NodeGroupInput"), nodes.new("NodeGroupOutput")
    setpos = nodes.new("GeometryNodeSetPosition")
    named = nodes.new("GeometryNodeInputNamedAttribute")
    named.data_type = 'FLOAT_VECTOR'
    named.inputs["Name"].default_value = "morph_offset"
    links.new(gin.outputs[0], setpos.inputs["Geometry"])
    links.new(named.outputs["Attribute"], setpos.inputs["Offset"])
    links.new(setpos.outputs["Geometry"], gout.inputs[0])
    return group


def _helper_node_group(helper):
    """Set Position offset = the helper object's vertex positions, by vertex index."""
    group = bpy.data.node_groups.new("MorphProbeHelper", 'GeometryNodeTree')
    group.interface.new_socket("Geometry", in_out='INPUT', socket_type='NodeSocketGeometry')
    group.interface.new_socket("Geometry", in_out='OUTPUT', socket_type='NodeSocketGeometry')
    nodes, links = group.nodes, group.links
    gin, gout = nodes.new("NodeGroupInput"), nodes.new("NodeGroupOutput")
    info = nodes.new("GeometryNodeObjectInfo")
    info.inputs["Object"].default_value = helper
    sample = nodes.new("GeometryNodeSampleIndex")
    sample.data_type, sample.domain = 'FLOAT_VECTOR', 'POINT'
    position, index = nodes.new("GeometryNodeInputPosition"), nodes.new("GeometryNodeInputIndex")
    setpos = nodes.new("GeometryNodeSetPosition")
    links.new(info.outputs["Geometry"], sample.inputs["Geometry"])
    links.new(position.outputs[0], sample.inputs["Value"])
    links.new(index.outputs[0], sample.inputs["Index"])
    links.new(gin.outputs[0], setpos.inputs["Geometry"])
    links.new(sample.outputs[0], setpos.inputs["Offset"])
    links.new(setpos.outputs["Geometry"], gout.inputs[0])
    return group


def alternatives(side, rounds, per_round=7):
    print(f"\n== alt: other output paths ({side * side:,} vertices) ==")
    scene = fresh_scene()
    # 1. Write the live key of the depsgraph's evaluated copy only.
    obj, kb, co = _key_grid(64, "EvalCopy")
    depsgraph = bpy.context.evaluated_depsgraph_get()
    lifted = co.copy()
    lifted[2::3] += 0.5
    keys_eval = obj.data.shape_keys.evaluated_get(depsgraph)
    keys_eval.key_blocks["Live"].points.foreach_set("co", lifted)
    depsgraph.update()
    untagged = obj.evaluated_get(depsgraph).data.vertices[0].co.z
    keys_eval = obj.data.shape_keys.evaluated_get(depsgraph)
    keys_eval.key_blocks["Live"].points.foreach_set("co", lifted)
    obj.update_tag(refresh={'DATA'})
    depsgraph.update()
    tagged = obj.evaluated_get(depsgraph).data.vertices[0].co.z
    kept = obj.data.shape_keys.evaluated_get(depsgraph).key_blocks["Live"].points[0].co.z
    print(f"  evaluated-copy write: mesh z without a tag {untagged:.2f}, with the object's "
          f"DATA tag {tagged:.2f} (0.50 = followed); the evaluated key holds {kept:.2f} "
          f"after that update (0.00: overwritten from the original)")
    bpy.data.objects.remove(obj)
    # 2. Geometry Nodes instead of a shape key, vs the live key, same grid size: the offsets
    # (result - rest) as an attribute of the object's own mesh, or as the positions of a
    # separate helper mesh read with Object Info + Sample Index (the object's mesh unwritten).
    key_obj, kb, co = _key_grid(side, "KeyPath")
    attr_obj = bench.grid(side, "AttrPath")
    attr = attr_obj.data.attributes.new("morph_offset", 'FLOAT_VECTOR', 'POINT')
    attr_obj.modifiers.new("Offset", 'NODES').node_group = _offset_node_group()
    helper_obj = bench.grid(side, "HelperPath")
    helper_mesh = bpy.data.meshes.new("MorphProbeOffsets")
    helper_mesh.vertices.add(len(co) // 3)
    helper = bpy.data.objects.new("MorphProbeOffsets", helper_mesh)
    scene.collection.objects.link(helper)
    helper_obj.modifiers.new("Offset", 'NODES').node_group = _helper_node_group(helper)
    offsets = [np.zeros_like(co), np.zeros_like(co)]
    offsets[1][2::3] = 0.25
    targets = [co, co + offsets[1]]
    state = {"which": None, "i": 0}

    def handler(scene, depsgraph=None):
        state["i"] += 1
        if state["which"] == "key":
            kb.points.foreach_set("co", targets[state["i"] % 2])
            key_obj.data.shape_keys.update_tag()
        elif state["which"] == "attr":
            attr.data.foreach_set("vector", offsets[state["i"] % 2])
        elif state["which"] == "helper":
            helper_mesh.vertices.foreach_set("co", offsets[state["i"] % 2])
            helper_mesh.update_tag()

    paths = (("key", key_obj, "live shape key (write + Key tag, as Morph)"),
             ("attr", attr_obj, "attribute of the object's mesh + GN Set Position"),
             ("helper", helper_obj, "helper mesh + GN Object Info/Sample Index"))
    bpy.app.handlers.frame_change_post.append(handler)
    frames = Frames()
    results = {which: [] for which, _o, _l in paths}
    cpu = {which: [] for which, _o, _l in paths}
    shown = (key_obj, attr_obj, helper_obj)
    try:
        for which, obj, label in paths:
            bench.only_visible(shown, obj)
            state["which"] = which
            zs = []
            for _ in range(2):
                scene.frame_set(frames())
                zs.append(obj.evaluated_get(bpy.context.evaluated_depsgraph_get())
                          .data.vertices[0].co.z)
            print(f"  (check) {label}: evaluated mesh follows the write: "
                  f"{abs(zs[1] - zs[0]) > 0.2}")
        for _ in range(rounds):
            for which, obj, label in paths:
                bench.only_visible(shown, obj)
                state["which"] = which
                frame_ms(scene, obj, frames())
                results[which] += [frame_ms(scene, obj, frames(), cpu[which])
                                   for _ in range(per_round)]
    finally:
        bpy.app.handlers.frame_change_post.remove(handler)
    for which, _obj, label in paths:
        print(f"  {label:52s} {spread(results[which])}  |  CPU "
              f"{statistics.median(cpu[which]):6.3f}")


# -- scene -------------------------------------------------------------------------
def scene_scan(count=2000, frames=61):
    """The frame handler's cost in a scene of many other objects: ``count`` empties next
    to the bench's idle stack (nothing to write), the handler as it is (one pass over the
    scene's objects) and as it was (continuity and evaluation each scanning them)."""
    print(f"\n== scene: frame handler next to {count} empties, idle stack, ms per frame: "
          f"median [quartiles] p10 of {frames} frames ==")
    lv, h = live(), handlers()
    scene = fresh_scene()
    bench.case_idle(16)
    for i in range(count):
        scene.collection.objects.link(bpy.data.objects.new(f"ProbeEmpty{i}", None))

    def before(scene, depsgraph=None):
        h.keep_continuity(scene, None)
        lv.evaluate_frame(scene, depsgraph)

    post = bpy.app.handlers.frame_change_post
    index = post.index(h.on_frame_change)
    original = post[index]
    times = {"now": [], "before": []}
    active = {"handler": original}

    def timed(scene, depsgraph=None):
        start = time.perf_counter()
        active["handler"](scene, depsgraph)
        times[active["label"]].append((time.perf_counter() - start) * 1000.0)

    post[index] = timed
    frame = Frames()
    try:
        for _ in range(frames):
            for label, handler in (("now", original), ("before", before)):
                active.update(label=label, handler=handler)
                scene.frame_set(frame())
    finally:
        post[index] = original
    for label, values in times.items():
        print(f"  {label:7s} {spread(values)}")


# -- maths -------------------------------------------------------------------------
def maths(side, runs=41):
    """The core deform functions on the bench's rest points: their time, the share of the
    input and output checks of ``_validate``, and the same call split over two threads
    (numpy releases the GIL) for the pointwise kinds, to show what the maths could gain."""
    from concurrent.futures import ThreadPoolExecutor
    print(f"\n== maths: core deform functions on {side * side:,} float32 points, ms, median "
          f"[quartiles] p10 of {runs} runs ==")
    core = bench.addon("morph_addon.global_deform")
    validate = bench.addon("morph_addon._validate")
    scene = fresh_scene()
    morph, _native = CASES["twist"](side)
    co = np.empty(len(morph.data.vertices) * 3, dtype=np.float32)
    morph.data.vertices.foreach_get("co", co)
    co = co.reshape(-1, 3)
    calls = {"taper": lambda c: core.taper(c, axis=2, start_scale=0.3, end_scale=1.0),
             "twist": lambda c: core.twist(c, 1.3, axis=2),
             "bend": lambda c: core.bend(c, 0.6, axis=2, direction=0)}
    pool = ThreadPoolExecutor(2)

    def timed(func):
        times = []
        for _ in range(runs):
            start = time.perf_counter()
            func()
            times.append((time.perf_counter() - start) * 1000.0)
        return times

    halves = (co[: len(co) // 2], co[len(co) // 2:])
    for name, call in calls.items():
        whole = timed(lambda: call(co))
        print(f"  {name:6s} one call                      {spread(whole)}")
        if name != "taper":      # taper's extent is global: halves would differ
            split = timed(lambda: np.concatenate(list(pool.map(call, halves))))
            same = np.array_equal(np.concatenate(list(pool.map(call, halves))), call(co))
            print(f"  {name:6s} two halves in two threads     {spread(split)} "
                  f"(bit-identical: {same})")
    print(f"  input check  _validate.points          "
          f"{spread(timed(lambda: validate.points(co, 'probe')))}")
    print(f"  output check _validate.finite_result   "
          f"{spread(timed(lambda: validate.finite_result(co, 'probe', co.dtype)))}")
    print(f"  np.isfinite(out).all() (live._apply)   "
          f"{spread(timed(lambda: np.all(np.isfinite(co))))}")
    print(f"  one copy of the points                  {spread(timed(co.copy))}")
    pool.shutdown()


# -- ratios ------------------------------------------------------------------------
def ratios(side, rounds, frames=7):
    """Morph / native per case as bench.measure takes it (frame_set until the evaluated
    mesh), the three sides alternating each round in one process: Morph as it is now,
    Morph writing as it did before (the Mesh tagged after each write too), the native
    modifier."""
    print(f"\n== ratios: {side * side:,} vertices, {rounds} rounds x {frames} frames, sides "
          f"alternating; ms: median [quartiles] p10 of the frames ==")
    lv = live()
    write = lv._write

    def write_before(obj, coords):
        write(obj, coords)
        if obj.data.shape_keys is not None:
            obj.data.update_tag()

    for name in ("taper", "twist", "bend", "warp"):
        scene = fresh_scene()
        morph, native = CASES[name](side)
        sides = (("after", morph, write), ("before", morph, write_before),
                 ("native", native, write))
        times = {label: [] for label, _obj, _w in sides}
        cpu = {label: [] for label, _obj, _w in sides}
        frame = Frames()
        try:
            for _ in range(rounds):
                for label, obj, writer in sides:
                    lv._write = writer
                    bench.only_visible((morph, native), obj)
                    for _ in range(2):
                        frame_ms(scene, obj, frame())
                    for _ in range(frames):
                        times[label].append(frame_ms(scene, obj, frame(), cpu[label]))
        finally:
            lv._write = write
        if lv.problems(morph):
            raise SystemExit(f"probe: Morph did not evaluate: {lv.problems(morph)}")
        med = {k: statistics.median(v) for k, v in times.items()}
        med_cpu = {k: statistics.median(v) for k, v in cpu.items()}
        for label in times:
            print(f"  {name:6s} {label:7s} {spread(times[label])}  |  CPU "
                  f"{med_cpu[label]:6.3f}")
        print(f"  {name:6s} ratio before {med['before'] / med['native']:.2f}, after "
              f"{med['after'] / med['native']:.2f} (CPU time: before "
              f"{med_cpu['before'] / med_cpu['native']:.2f}, after "
              f"{med_cpu['after'] / med_cpu['native']:.2f})", flush=True)


def profile_handler(side, frames=30, cases=PROFILE_CASES, top=14):
    """cProfile of Morph's frame handler (frame_change_post) over ``frames`` frames per
    case: per-frame wall ms of the handler and of the whole frame_set, and the functions
    with the most own process CPU time (ms per frame), so the Python around the maths is
    measured."""
    import cProfile
    import pstats
    print(f"\n== profile: cProfile of Morph's handler ({side * side:,} vertices), "
          f"{frames} frames per case, ms per frame ==")
    h = handlers()
    for name in cases:
        scene = fresh_scene()
        morph, native = CASES[name](side)
        bench.only_visible((morph, native), morph)
        post = bpy.app.handlers.frame_change_post
        index = post.index(h.on_frame_change)
        original = post[index]
        # Process CPU time: on a shared machine less disturbed than wall time (it counts
        # every thread of the process, Blender's workers included while the handler runs).
        prof = cProfile.Profile(time.process_time)
        spent = []

        def handler(scene, depsgraph=None):
            start = time.perf_counter()
            prof.enable()
            try:
                original(scene, depsgraph)
            finally:
                prof.disable()
                spent.append((time.perf_counter() - start) * 1000.0)

        seq = Frames()
        for _ in range(3):
            frame_ms(scene, morph, seq())
        post[index] = handler
        totals = []
        try:
            for _ in range(frames):
                totals.append(frame_ms(scene, morph, seq()))
        finally:
            post[index] = original
        stats = pstats.Stats(prof)
        rows = sorted(stats.stats.items(), key=lambda kv: kv[1][2], reverse=True)[:top]
        print(f"{name}: frame_set {statistics.median(totals):.3f} ms wall, handler "
              f"(profiled) {statistics.median(spent):.3f} ms wall; below: process CPU ms per "
              f"frame")
        for (path, line, func), (_cc, calls, tottime, cumtime, _) in rows:
            where = os.path.basename(path) if path != "~" else "builtin"
            print(f"   {tottime * 1000.0 / frames:8.3f} own {cumtime * 1000.0 / frames:8.3f} cum "
                  f"{calls / frames:7.1f} calls  {where}:{line} {func}")


# -- main --------------------------------------------------------------------------
SECTIONS = ("count", "split", "floor", "alt", "scene", "maths", "ratios", "profile")


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--only", default=os.environ.get("PROBE_ONLY", ""))
    parser.add_argument("--side", type=int, default=int(os.environ.get("PROBE_SIDE", 512)))
    parser.add_argument("--rounds", type=int, default=int(os.environ.get("PROBE_ROUNDS", 9)))
    argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
    args = parser.parse_args(argv)
    only = [w.strip() for w in args.only.split(",") if w.strip()] or SECTIONS
    bench.install()
    print(f"Blender {bpy.app.version_string}, numpy {np.__version__}, grid side {args.side} "
          f"({args.side * args.side:,} vertices)")
    if "count" in only:
        count_evaluations(min(args.side, 128))
    if "split" in only:
        handler_split(args.side, args.rounds)
    if "floor" in only:
        floor_split(args.side, args.rounds)
    if "alt" in only:
        alternatives(args.side, args.rounds)
    if "scene" in only:
        scene_scan()
    if "maths" in only:
        maths(args.side)
    if "ratios" in only:
        ratios(args.side, args.rounds)
    if "profile" in only:
        profile_handler(args.side)


main()
sys.stdout.flush()
if __name__ == "__main__":
    os._exit(0)   # the bpy module can crash at interpreter exit (see tests/run.py)
