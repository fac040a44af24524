# SPDX-License-Identifier: GPL-3.0-or-later
"""Reliability (issue 8): every deformer kind renders in a fresh process as the viewport
shows it, bakes to what it shows live, survives add-on reloads, linked libraries and
overrides, mesh edits under bound deformers, and a seeded random sequence of 50 undoable
operations undone and redone step by step; plus a tiny run of bench/load.py.

The all-kinds scene is built from ``KIND_SCENE``: one row per object. A new deformer kind
gets a row there (``test_table_covers_every_kind`` fails until it has one) and every
test below then covers it."""

import json
import math
import os
import random
import tempfile
import textwrap
import unittest

import bmesh
import bpy
import numpy as np

from tests.blender.support import (
    ADDON_MODULE, MorphTestCase, activate, add_cylinder, add_deformer, add_grid,
    addon_handler_counts, addon_module, captured_stderr, core, ensure_enabled,
    evaluated_positions, live, path, reset_scene, rest_positions, run_fresh, select_only, settle,
    tracebacks,
)

#: frames compared between the viewport and a fresh process's animation render
RENDER_FRAMES = (1, 7, 23)
LAST_FRAME = 23
#: the viewport and a reopened file / a bake / a render agree to this (float32 data)
EXACT = 1e-6


# -- the all-kinds scene --------------------------------------------------------------
def column(name, depth=2.0, cuts=4):
    """A cylinder with rings along its height (global deformers need some)."""
    obj = add_cylinder(vertices=12, depth=depth, name=name)
    bpy.ops.object.mode_set(mode='EDIT')
    bpy.ops.mesh.select_all(action='SELECT')
    bpy.ops.mesh.subdivide(number_cuts=cuts)
    bpy.ops.object.mode_set(mode='OBJECT')
    return obj


def sheet(name):
    return add_grid(x=8, y=8, size=2.0, name=name)


def strip(name):
    obj = add_grid(x=20, y=4, size=2.0, name=name)
    obj.scale = (2.0, 0.5, 1.0)
    bpy.ops.object.transform_apply(location=False, rotation=False, scale=True)
    return obj


def key_deformer(obj, d, prop, first, last):
    """Keyframe deformer property ``prop`` from ``first`` (frame 1) to ``last``."""
    setattr(d, prop, first)
    obj.keyframe_insert(path(d, prop), frame=1)
    setattr(d, prop, last)
    obj.keyframe_insert(path(d, prop), frame=LAST_FRAME)


def key_lattice_point(lat, index, offset):
    point = lat.data.points[index]
    data_path = f"points[{index}].co_deform"
    lat.data.keyframe_insert(data_path, frame=1)
    point.co_deform = tuple(np.array(point.co_deform) + offset)
    lat.data.keyframe_insert(data_path, frame=LAST_FRAME)


def build_taper(obj):
    key_deformer(obj, add_deformer('TAPER'), "end_scale", 1.0, 0.4)


def build_twist(obj):
    key_deformer(obj, add_deformer('TWIST'), "twist_factor", 0.0, 1.5)


def build_bend(obj):
    key_deformer(obj, add_deformer('BEND', bend_center=-1.0), "bend_rate", 0.0, 0.6)


def build_matrix_field(obj):
    # Time-dependent (t) and a keyframed parameter (a).
    d = add_deformer('MATRIX_FIELD', m00="1 + 0.2*sin(3*t)", m01="a*z")
    key_deformer(obj, d, "param_a", 0.0, 0.5)


def build_warp(obj):
    select_only(obj, [0, 1])
    bpy.ops.object.mode_set(mode='EDIT')
    d = add_deformer('WARP', reach=3, shape=1)
    bpy.ops.object.mode_set(mode='OBJECT')
    key_deformer(obj, d, "displacement", (0.0, 0.0, 0.0), (0.2, 0.0, 0.8))


def build_ffd(obj):
    assert bpy.ops.morph.add_ffd(resolution=(3, 3, 3)) == {'FINISHED'}
    lat = obj.morph.deformers[-1].lattice_object
    key_lattice_point(lat, 26, (0.3, 0.2, 0.25))    # a top corner
    key_lattice_point(lat, 13, (0.0, 0.0, 0.3))     # the centre


def build_grid2d(obj):
    assert bpy.ops.morph.add_grid2d(cells=(2, 2)) == {'FINISHED'}
    lat = obj.morph.deformers[-1].grid_object
    key_lattice_point(lat, 4, (0.3, -0.2, 0.0))     # the middle point


def build_polyline(obj):
    assert bpy.ops.morph.add_polyline(source='LINE', points=3) == {'FINISHED'}
    end = obj.morph.deformers[-1].curve_object.data.splines[0].points[2]
    end.keyframe_insert("co", frame=1)
    x = end.co[0]
    end.co = (x * math.cos(0.5), x * math.sin(0.5), 0.0, 1.0)
    end.keyframe_insert("co", frame=LAST_FRAME)


def build_blend_space(obj):
    """Three user shape keys around the base (2D), the position keyframed."""
    for name, scale in (("Wide", (1.6, 1.0, 1.0)), ("Tall", (1.0, 1.0, 1.5)),
                        ("Thin", (0.5, 0.5, 1.0))):
        if obj.data.shape_keys is None:
            obj.shape_key_add(name="Basis", from_mix=False)
        kb = obj.shape_key_add(name=name, from_mix=False)
        co = rest_positions(obj) * scale
        kb.points.foreach_set("co", co.astype(np.float32).ravel())
    assert bpy.ops.morph.add_blend_space(dimensions='2D') == {'FINISHED'}
    key_deformer(obj, obj.morph.deformers[-1], "blend_position", (0.0, 0.0), (0.5, 0.3))


def build_stack(obj):
    """Several kinds on one object: an FFD's input changes every frame (it rebinds)."""
    key_deformer(obj, add_deformer('TWIST'), "twist_factor", 0.0, 1.0)
    build_ffd(obj)
    add_deformer('TAPER', end_scale=0.6)


#: (object name, kinds it exercises, mesh maker, builder adding + animating the stack)
KIND_SCENE = (
    ("K_Taper", ('TAPER',), column, build_taper),
    ("K_Twist", ('TWIST',), column, build_twist),
    ("K_Bend", ('BEND',), column, build_bend),
    ("K_Matrix", ('MATRIX_FIELD',), column, build_matrix_field),
    ("K_Warp", ('WARP',), sheet, build_warp),
    ("K_FFD", ('FFD',), column, build_ffd),
    ("K_Grid", ('GRID2D',), sheet, build_grid2d),
    ("K_Polyline", ('POLYLINE',), strip, build_polyline),
    ("K_Blend", ('BLEND_SPACE',), column, build_blend_space),
    ("K_Stack", ('TWIST', 'FFD', 'TAPER'), column, build_stack),
)
KIND_OBJECTS = tuple(row[0] for row in KIND_SCENE)


def all_kinds_scene():
    """Every row of KIND_SCENE built side by side; the scene is left at frame 1."""
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = 1, LAST_FRAME
    for i, (name, _kinds, make, build) in enumerate(KIND_SCENE):
        obj = make(name)
        obj.location.x = 3.0 * i
        activate(obj)
        build(obj)
        activate(obj)
    scene.frame_set(1)
    return [bpy.data.objects[name] for name in KIND_OBJECTS]


def positions_at(names, frames):
    out = {}
    for frame in frames:
        bpy.context.scene.frame_set(frame)
        for name in names:
            out[(name, frame)] = evaluated_positions(bpy.data.objects[name])
    return out


def scene_problems(names):
    return {name: live().problems(bpy.data.objects[name]) for name in names
            if live().problems(bpy.data.objects[name])}


def save_scene(filepath, frame=5):
    """Save at a frame that is not the first (a reopened file starts elsewhere)."""
    bpy.context.scene.frame_set(frame)
    bpy.ops.wm.save_as_mainfile(filepath=filepath)


#: Child-process prologue: enable the add-on, open ``filepath``, and helpers to read the
#: live key (no user shape keys here: it holds the positions the renderer shows) and the
#: Morph messages of the all-kinds objects.
CHILD_PROLOGUE = """
import json, os, sys, numpy as np, bpy
bpy.ops.preferences.addon_enable(module={addon!r})
bpy.ops.wm.open_mainfile(filepath={filepath!r})
live = sys.modules[{addon!r} + ".operators.live"]
NAMES = {names!r}
def live_positions(obj):
    kb = obj.data.shape_keys.key_blocks[obj.morph.live_key]
    co = np.empty(len(kb.points) * 3, np.float32)
    kb.points.foreach_get("co", co)
    return co.tolist()
def evaluated(obj):
    mesh = obj.evaluated_get(bpy.context.evaluated_depsgraph_get()).data
    co = np.empty(len(mesh.vertices) * 3, np.float32)
    mesh.vertices.foreach_get("co", co)
    return co.tolist()
"""


def child_script(filepath, body, names=KIND_OBJECTS):
    return (CHILD_PROLOGUE.format(addon=ADDON_MODULE, filepath=filepath, names=list(names))
            + textwrap.dedent(body) + "\nsys.stdout.flush(); sys.stderr.flush(); os._exit(0)\n")


class TestKindTable(unittest.TestCase):

    def test_table_covers_every_kind(self):
        kinds = addon_module("operators.kinds")
        covered = {k for row in KIND_SCENE for k in row[1]}
        self.assertEqual(sorted(set(kinds.KINDS) - covered), [],
                         "a deformer kind has no row in KIND_SCENE (add one)")


class TestRenderEqualsViewport(MorphTestCase):
    """Item 1: an animation render of the reopened file, in a fresh process, shows at
    every frame what the viewport showed (extends test_persistence's two-object test to
    every kind and to frames up to the end of the animation)."""

    def test_every_kind_renders_as_the_viewport_shows_it(self):
        all_kinds_scene()
        frames = list(range(1, LAST_FRAME + 1))
        expected = positions_at(KIND_OBJECTS, frames)
        self.assertEqual(scene_problems(KIND_OBJECTS), {})
        for name in KIND_OBJECTS:
            self.assertNotClose(expected[(name, LAST_FRAME)], expected[(name, 1)], msg=name)
        tmp = tempfile.mkdtemp()
        scene = self.scene
        bpy.ops.object.camera_add(location=(12, -30, 2), rotation=(1.5, 0, 0))
        scene.camera = bpy.context.object
        scene.render.engine = 'BLENDER_WORKBENCH'
        scene.render.resolution_x = scene.render.resolution_y = 8
        scene.render.filepath = os.path.join(tmp, "frame_")
        scene.frame_start, scene.frame_end, scene.frame_step = 1, LAST_FRAME, 1
        filepath = os.path.join(tmp, "all_kinds.blend")
        save_scene(filepath, frame=5)
        out = os.path.join(tmp, "seen.json")
        proc, _seconds = run_fresh(child_script(filepath, f"""
            seen, problems = {{}}, {{}}
            def grab(scene, depsgraph=None):
                for name in NAMES:
                    obj = bpy.data.objects[name]
                    seen[f"{{name}}:{{scene.frame_current}}"] = live_positions(obj)
                    if live.problems(obj):
                        problems[f"{{name}}:{{scene.frame_current}}"] = live.problems(obj)
            bpy.app.handlers.render_post.append(grab)
            bpy.ops.render.render(animation=True)
            json.dump({{"seen": seen, "problems": problems}}, open({out!r}, "w"))
        """), timeout=300)
        self.assertEqual(proc.returncode, 0, proc.stdout[-2000:] + proc.stderr[-3000:])
        self.assertEqual(tracebacks(proc.stderr), [])
        result = json.load(open(out))
        self.assertEqual(result["problems"], {})
        seen = result["seen"]
        self.assertEqual(sorted({int(k.split(":")[1]) for k in seen}), frames)
        for frame in frames:
            for name in KIND_OBJECTS:
                got = np.array(seen[f"{name}:{frame}"]).reshape(-1, 3)
                self.assertClose(got, expected[(name, frame)], atol=EXACT,
                                 msg=f"{name} frame {frame}")
        self.assertTrue(os.path.exists(os.path.join(tmp, f"frame_{LAST_FRAME:04d}.png")))


class TestBakeEqualsLive(MorphTestCase):
    """Item 2: every kind bakes to exactly what it shows live at every frame, and the
    baked file plays the same with the add-on disabled (extends test_persistence's bake
    test to every kind)."""

    def test_every_kind_bakes_to_the_live_result_and_plays_without_the_addon(self):
        all_kinds_scene()
        frames = list(range(1, LAST_FRAME + 1))
        live_result = positions_at(KIND_OBJECTS, frames)
        for name in KIND_OBJECTS:
            obj = bpy.data.objects[name]
            activate(obj)
            self.assertEqual(bpy.ops.morph.bake_stack(frame_start=1, frame_end=LAST_FRAME),
                             {'FINISHED'}, name)
            self.assertTrue(obj.morph.baked, name)
        # Played backwards: no frame depends on the one before.
        baked = positions_at(KIND_OBJECTS, frames[::-1])
        for k in live_result:
            self.assertClose(baked[k], live_result[k], atol=EXACT, msg=f"baked {k}")
        for name, found in scene_problems(KIND_OBJECTS).items():
            self.assertEqual([m for m in found if not m.startswith("Baked")], [], name)
        filepath = os.path.join(tempfile.mkdtemp(), "baked_kinds.blend")
        save_scene(filepath, frame=9)
        bpy.ops.preferences.addon_disable(module=ADDON_MODULE)
        try:
            self.assertFalse(hasattr(bpy.types.Object, "morph"))
            bpy.ops.wm.open_mainfile(filepath=filepath)
            without = positions_at(KIND_OBJECTS, frames)
        finally:
            ensure_enabled()
        for k in live_result:
            self.assertClose(without[k], live_result[k], atol=EXACT, msg=f"add-on disabled {k}")


# -- undo ---------------------------------------------------------------------------
UNDO_STEPS = 50
UNDO_SEED = 10


def _plain(value):
    """A comparable copy of an RNA value (pointers by name, arrays as tuples)."""
    if isinstance(value, bpy.types.ID):
        return ("ID", value.name)
    if isinstance(value, (int, float, str, bool)) or value is None:
        return value
    try:
        return tuple(_plain(v) for v in value)
    except TypeError:
        return repr(value)


def rna_values(struct):
    out = {}
    for prop in struct.bl_rna.properties:
        ident = prop.identifier
        if ident == "rna_type":
            continue
        value = getattr(struct, ident)
        if prop.type == 'COLLECTION':
            out[ident] = tuple(tuple(sorted(rna_values(item).items())) for item in value)
        elif prop.type == 'POINTER' and not isinstance(value, bpy.types.ID):
            continue
        else:
            out[ident] = _plain(value)
    return out


def animation_of(id_data):
    """(data path, index, keyframe points (frame, value, interpolation)) of every F-Curve
    and driver animating ``id_data``."""
    if id_data is None:
        return None
    animpaths = addon_module("operators.animpaths")
    curves = []
    for fcurves in animpaths.fcurve_collections(id_data):
        for fc in fcurves:
            curves.append((fc.data_path, fc.array_index,
                           tuple((tuple(k.co), k.interpolation) for k in fc.keyframe_points)))
    return sorted(curves)


def undo_state(name="U"):
    """What undo must restore: objects, the mesh, its shape keys (the live key, which
    Morph recomputes, separately), the animation and the Morph stack."""
    obj = bpy.data.objects[name]
    stack = obj.morph
    keys = obj.data.shape_keys
    state = {
        "objects": tuple(sorted((o.name, o.type) for o in bpy.data.objects)),
        "mesh": rest_positions(obj),
        "shape keys": None if keys is None else tuple(
            (kb.name, kb.value, kb.mute, kb.relative_key.name, kb.vertex_group,
             kb.slider_min, kb.slider_max) for kb in keys.key_blocks),
        "animation": (animation_of(obj), animation_of(keys)),
        "stack": tuple(sorted((k, v) for k, v in rna_values(stack).items()
                              if k != "deformers")),
        "deformers": tuple(tuple(sorted(rna_values(d).items())) for d in stack.deformers),
        "evaluated": evaluated_positions(obj),
    }
    if keys is not None:
        for kb in keys.key_blocks:
            co = np.empty(len(kb.points) * 3, np.float32)
            kb.points.foreach_get("co", co)
            state[f"key data {kb.name}"] = co.reshape(-1, 3).astype(np.float64)
    return state


def state_differences(got, expected, live_key_names=()):
    """Readable differences; arrays exactly equal, except Morph's live key and the
    evaluated mesh (recomputed after undo), to 1e-6."""
    out = []
    for k in sorted(set(got) | set(expected)):
        if k not in got or k not in expected:
            out.append(f"{k}: only in {'the restored' if k in got else 'the expected'} state")
            continue
        a, b = got[k], expected[k]
        if isinstance(a, np.ndarray):
            tolerant = k == "evaluated" or k[len("key data "):] in live_key_names
            if a.shape != b.shape:
                out.append(f"{k}: shape {a.shape} != {b.shape}")
            elif not (np.allclose(a, b, rtol=0, atol=EXACT) if tolerant
                      else np.array_equal(a, b)):
                out.append(f"{k}: max deviation {float(np.max(np.abs(a - b))):g}")
        elif a != b:
            if k == "deformers" and len(a) == len(b):
                for i, (x, y) in enumerate(zip(a, b)):
                    if x != y:
                        out.append(f"deformer {i}: {sorted(set(x) ^ set(y))[:6]}")
            else:
                out.append(f"{k}: {str(a)[:300]} != {str(b)[:300]}")
    return out


#: kind -> [(property, kind of value, candidates)] edited by the random sequence
EDITABLE = {
    'TAPER': [("end_scale", "float", (0.3, 0.7, 1.4)), ("axis", "enum", ('X', 'Z'))],
    'TWIST': [("twist_factor", "float", (-1.5, 0.4, 2.0)), ("axis", "enum", ('Y', 'Z'))],
    'BEND': [("bend_rate", "float", (-0.8, 0.3, 0.9))],
    'MATRIX_FIELD': [("m01", "string", ("0.1*z", "a*x", "0")),
                     ("param_a", "float", (0.0, 0.5, 1.0))],
    'WARP': [("seed_group", "string", ("seeds", "")), ("reach", "int", (1, 2, 4)),
             ("displacement", "value", ("(0.0, 0.0, 0.5)", "(0.3, 0.1, 0.0)"))],
    'FFD': [("ffd_outside", "enum", ('KEEP', 'FALLOFF'))],
    'GRID2D': [],
    'POLYLINE': [],
    'BLEND_SPACE': [("blend_position", "value", ("(0.5, 0.0)", "(1.0, 0.0)"))],
}
COMMON = [("strength", "float", (0.25, 0.5, 1.0))]
KEYFRAMED = {'TAPER': "end_scale", 'TWIST': "twist_factor", 'BEND': "bend_rate",
             'MATRIX_FIELD': "param_a", 'BLEND_SPACE': "blend_position"}
SIMPLE_KINDS = ('TAPER', 'TWIST', 'BEND', 'MATRIX_FIELD', 'WARP')


def morph_op(name, **props):
    """``bpy.ops.morph.<name>``; it must be flagged UNDO (the UI pushes a step after it)."""
    assert 'UNDO' in getattr(bpy.types, "MORPH_OT_" + name).bl_options, f"{name} is not undoable"
    return getattr(bpy.ops.morph, name)(**props)


class RandomSession:
    """Picks and runs a seeded random sequence of undoable Morph operations on "U"."""

    def __init__(self, seed):
        self.rng = random.Random(seed)

    @property
    def obj(self):
        return bpy.data.objects["U"]

    def choices(self):
        obj = self.obj
        stack = obj.morph
        n = len(stack.deformers)
        ops = [("add", 3 if n < 4 else 1)]
        if n and not stack.baked:
            ops += [("remove", 1), ("edit", 4), ("keyframe", 2), ("toggle", 2),
                    ("duplicate", 1), ("bind", 1)]
            if n > 1:
                ops.append(("move", 2))
        if n:
            ops += [("apply", 1), ("bake", 1)] if not stack.baked else [("free bake", 2)]
        ops.append(("toggle stack", 0.5))
        return ops

    def pick(self):
        ops = self.choices()
        return self.rng.choices([o for o, _ in ops], weights=[w for _, w in ops])[0]

    @staticmethod
    def animated(d, prop):
        animpaths = addon_module("operators.animpaths")
        data_path = d.path_from_id(prop)
        return any(fc.data_path == data_path
                   for fcs in animpaths.fcurve_collections(d.id_data) for fc in fcs)

    def pick_active(self):
        """Click a deformer in the list (part of the next undo step, as in the UI)."""
        stack = self.obj.morph
        if stack.deformers:
            stack.active_index = self.rng.randrange(len(stack.deformers))

    def step(self, op):
        """Run ``op`` (an operator, or a property edit as the UI makes it) and push an
        undo step; returns (its label, None), or (None, why) when the add-on refused it."""
        rng, obj = self.rng, self.obj
        stack = obj.morph
        d = stack.active
        try:
            if op == "add":
                choice = rng.choice(SIMPLE_KINDS + ('FFD', 'GRID2D', 'POLYLINE', 'BLEND_SPACE'))
                if choice == 'BLEND_SPACE':
                    label, result = "add blend space", morph_op("add_blend_space")
                elif choice == 'FFD':
                    label, result = "add FFD", morph_op("add_ffd", resolution=(2, 3, 2))
                elif choice == 'GRID2D':
                    label, result = "add 2D grid", morph_op("add_grid2d", cells=(2, 1),
                                                                            plane='XZ')
                elif choice == 'POLYLINE':
                    label, result = "add polyline", morph_op("add_polyline", points=3)
                else:
                    label, result = f"add {choice}", morph_op("add_deformer", kind=choice)
            elif op == "remove":
                label, result = f"remove {d.name}", morph_op("remove_deformer")
            elif op == "move":
                i = stack.active_index
                direction = 'UP' if i == len(stack.deformers) - 1 or (i and rng.random() < 0.5) \
                    else 'DOWN'
                label, result = (f"move {d.name} {direction}",
                                 morph_op("move_deformer", direction=direction))
            elif op == "duplicate":
                label, result = f"duplicate {d.name}", morph_op("duplicate_deformer")
            elif op == "bind":
                label, result = f"bind {d.name}", morph_op("bind_deformer")
            elif op == "apply":
                keep = rng.random() < 0.3
                label, result = (f"apply (keep deformers {keep})",
                                 morph_op("apply_stack", keep_deformers=keep))
            elif op == "bake":
                label, result = "bake 1-4", morph_op("bake_stack", frame_start=1, frame_end=4)
            elif op == "free bake":
                label, result = "free bake", morph_op("free_bake")
            elif op == "toggle":
                prop = rng.choice(("enabled", "show_viewport"))
                label = f"toggle {d.name}.{prop}"
                result = bpy.ops.wm.context_toggle(data_path=f"object.{d.path_from_id(prop)}")
            elif op == "toggle stack":
                label = "toggle the stack"
                result = bpy.ops.wm.context_toggle(data_path="object.morph.enabled")
            elif op == "edit":
                prop, kind, values = rng.choice(EDITABLE[d.kind] + COMMON)
                value = rng.choice(values)
                label = f"set {d.name}.{prop} = {value}"
                operator = getattr(bpy.ops.wm, f"context_set_{kind}")
                result = operator(data_path=f"object.{d.path_from_id(prop)}", value=value)
                if self.animated(d, prop):
                    # An animated value edited without a key is gone at the next
                    # animation update (undo included): key it, as auto-keying does.
                    obj.keyframe_insert(d.path_from_id(prop),
                                        frame=bpy.context.scene.frame_current)
                    label += " (keyed)"
            elif op == "keyframe":
                prop = KEYFRAMED.get(d.kind, "strength")
                frame = rng.randint(1, 10)
                label = f"keyframe {d.name}.{prop} at {frame}"
                # What I over a field does: insert a key, push an undo step.
                result = {'FINISHED'} if obj.keyframe_insert(d.path_from_id(prop),
                                                             frame=frame) else {'CANCELLED'}
            else:
                raise AssertionError(op)
        except RuntimeError as exc:      # the operator reported an error
            return None, str(exc).strip().splitlines()[-1]
        if result != {'FINISHED'}:
            return None, f"{op}: {result}"
        bpy.ops.ed.undo_push(message=label)
        return label, None


def undo_seed():
    return int(os.environ.get("MORPH_UNDO_SEED", UNDO_SEED))


class TestRandomUndo(MorphTestCase):
    """Item 3: 50 random operations, each an undo step; undo all (every intermediate
    state restored, named by the operation that made it), redo all."""

    def setUp(self):
        super().setUp()
        edit = bpy.context.preferences.edit
        self._undo_steps = edit.undo_steps
        edit.undo_steps = UNDO_STEPS + 20

    def tearDown(self):
        bpy.context.preferences.edit.undo_steps = self._undo_steps

    def assertState(self, expected, context, reevaluate=False):
        obj = bpy.data.objects["U"]
        live_names = {obj.morph.live_key} if obj.data.shape_keys else set()
        self.assertEqual(state_differences(undo_state(), expected, live_names), [], context)
        if reevaluate:
            # What Morph derived before (rest shape, bindings) must not outlive the
            # undo: evaluating the restored stack again gives the same result.
            live().evaluate_object(obj, force=True)
            self.assertEqual(state_differences(undo_state(), expected, live_names), [],
                             context + ", evaluated again")

    def test_seeded_random_operations_undo_and_redo_exactly(self):
        seed = undo_seed()
        print(f"\nMORPH_UNDO_SEED={seed}")
        obj = column("U", cuts=3)
        obj.shape_key_add(name="Basis", from_mix=False)
        wide = obj.shape_key_add(name="Wide", from_mix=False)
        co = rest_positions(obj)
        co[:, 0] *= 1.5
        wide.points.foreach_set("co", co.astype(np.float32).ravel())
        wide.value = 0.25
        group = obj.vertex_groups.new(name="seeds")
        group.add([0, 1, 2], 1.0, 'REPLACE')
        activate(obj)
        bpy.ops.ed.undo_push(message="start")
        states, labels, refused = [undo_state()], ["start"], []
        session = RandomSession(seed)
        while len(labels) <= UNDO_STEPS:
            op = session.pick()
            session.pick_active()
            before = undo_state()
            label, why = session.step(op)
            if label is None:
                refused.append(why)
                self.assertState(before, f"seed {seed}: refused '{op}' ({why}) changed "
                                         "the state")
                continue
            labels.append(label)
            states.append(undo_state())
        print(f"MORPH_UNDO_SEED={seed}: " + "; ".join(labels[1:]))
        print(f"  refused: {len(refused)}: " + "; ".join(sorted(set(refused)))[:600])
        self.assertGreaterEqual(len({lab.split()[0] for lab in labels[1:]}), 5,
                                "the sequence exercises most kinds of operation")
        self.assertNotEqual(state_differences(states[-1], states[0]), [])
        for i in range(UNDO_STEPS, 0, -1):
            self.assertEqual(bpy.ops.ed.undo(), {'FINISHED'})
            self.assertState(states[i - 1], f"seed {seed}: undoing step {i} '{labels[i]}' "
                                            f"did not restore the state after step {i - 1} "
                                            f"'{labels[i - 1]}'", reevaluate=True)
        for i in range(1, UNDO_STEPS + 1):
            self.assertEqual(bpy.ops.ed.redo(), {'FINISHED'})
            self.assertState(states[i], f"seed {seed}: redoing step {i} '{labels[i]}'",
                             reevaluate=True)


class TestDuplicateInAGrowingStack(MorphTestCase):
    """Found by the random undo sequence (seed 3, fixed in 2458c07): Duplicate on a stack of
    8 deformers read the source deformer after ``deformers.add()`` had moved the items
    (a hang or a segfault, so it runs in a fresh process)."""

    def test_duplicate_at_every_stack_size_in_a_fresh_process(self):
        script = textwrap.dedent(f"""
            import faulthandler, os, sys, bpy
            faulthandler.dump_traceback_later(45, exit=True)  # a hang (not a busy machine) ends with exit 1
            bpy.ops.preferences.addon_enable(module={ADDON_MODULE!r})
            for n in range(1, 13):
                bpy.ops.wm.read_homefile(use_empty=True)
                bpy.ops.mesh.primitive_cylinder_add()
                obj = bpy.context.object
                for _ in range(n):
                    bpy.ops.morph.add_deformer(kind='TWIST')
                obj.morph.deformers[0].twist_factor = 0.125
                obj.morph.active_index = 0
                bpy.ops.morph.duplicate_deformer()
                copied = obj.morph.deformers[1]
                assert (copied.kind, copied.twist_factor) == ('TWIST', 0.125), (n, copied.kind)
                print("duplicated in a stack of", n, flush=True)
            sys.stdout.flush(); os._exit(0)
        """)
        proc, _seconds = run_fresh(script, timeout=60)
        self.assertEqual(proc.returncode, 0, proc.stdout[-600:] + proc.stderr[-1500:])


class TestReload(MorphTestCase):
    """Item 4: five disable/enable cycles in one session with the all-kinds scene open:
    each handler list holds the add-on's functions once, nothing is printed as an error,
    and every kind still evaluates as before (test_install checks registration, and
    test_persistence total handler counts; this adds the stacks and the per-list counts)."""

    def test_five_reloads_keep_handlers_and_every_stack_evaluating(self):
        all_kinds_scene()
        frames = (1, 12, LAST_FRAME)
        expected = positions_at(KIND_OBJECTS, frames)
        counts = addon_handler_counts()
        self.assertTrue(counts["frame_change_post"] == counts["depsgraph_update_post"] == 1)
        with captured_stderr() as cap:
            for cycle in range(1, 6):
                bpy.ops.preferences.addon_disable(module=ADDON_MODULE)
                self.assertEqual(sum(addon_handler_counts().values()), 0, f"cycle {cycle}")
                self.scene.frame_set(3 + cycle)          # plays while disabled
                ensure_enabled()
                self.assertEqual(addon_handler_counts(), counts, f"cycle {cycle}")
                got = positions_at(KIND_OBJECTS, frames[::-1])
                for k in expected:
                    self.assertClose(got[k], expected[k], atol=EXACT, msg=f"cycle {cycle} {k}")
                self.assertEqual(scene_problems(KIND_OBJECTS), {}, f"cycle {cycle}")
            # Parameters still evaluate through their update callbacks.
            d = bpy.data.objects["K_Taper"].morph.deformers[0]
            d.start_scale = 0.5
            gd = core("global_deform")
            obj = bpy.data.objects["K_Taper"]
            self.assertClose(evaluated_positions(obj),
                             gd.taper(rest_positions(obj), start_scale=0.5, end_scale=d.end_scale),
                             atol=1e-5)
        self.assertEqual(tracebacks(cap.text), [])
        self.assertNotIn("Error", cap.text)


class TestLinkedLibrary(MorphTestCase):
    """Item 5: the all-kinds objects linked (not appended) from a library, and library
    overrides of them, opened in a fresh process: shown as the library saved them, each
    refused with a read-only message, nothing raised in a handler, while frames play and
    a render runs (test_stack and test_robustness check the message in this process)."""

    def test_linked_and_overridden_stacks_in_a_fresh_process(self):
        all_kinds_scene()
        tmp = tempfile.mkdtemp()
        library = os.path.join(tmp, "library.blend")
        save_scene(library, frame=5)
        saved = positions_at(KIND_OBJECTS, (5,))
        files = {}
        for mode in ("linked", "override"):
            scene = reset_scene()
            with bpy.data.libraries.load(library, link=True) as (_src, dst):
                dst.objects = list(KIND_OBJECTS)
            for obj in dst.objects:
                scene.collection.objects.link(obj)
                if mode == "override":
                    obj.override_create(remap_local_usages=True)
            scene.frame_end = LAST_FRAME
            bpy.ops.object.camera_add(location=(12, -30, 2), rotation=(1.5, 0, 0))
            scene.camera = bpy.context.object
            scene.render.engine = 'BLENDER_WORKBENCH'
            scene.render.resolution_x = scene.render.resolution_y = 8
            scene.render.filepath = os.path.join(tmp, f"{mode}_")
            files[mode] = os.path.join(tmp, f"{mode}.blend")
            bpy.ops.wm.save_as_mainfile(filepath=files[mode])
        out = os.path.join(tmp, "seen.json")
        proc, _seconds = run_fresh(child_script(files["linked"], f"""
            report = {{}}
            for mode, filepath in (("linked", {files["linked"]!r}),
                                   ("override", {files["override"]!r})):
                bpy.ops.wm.open_mainfile(filepath=filepath)
                scene = bpy.context.scene
                seen = report[mode] = {{}}
                for frame in (1, 12, {LAST_FRAME}, 2):
                    scene.frame_set(frame)
                    for name in NAMES:
                        obj = bpy.data.objects[name]
                        seen[f"{{name}}:{{frame}}"] = evaluated(obj)
                for name in NAMES:
                    obj = bpy.data.objects[name]
                    bpy.context.view_layer.objects.active = obj
                    seen[f"{{name}}:status"] = live.status(obj)
                    seen[f"{{name}}:library"] = obj.library is not None
                    seen[f"{{name}}:override"] = obj.override_library is not None
                    seen[f"{{name}}:can add"] = bpy.ops.morph.add_deformer.poll()
                    seen[f"{{name}}:can bake"] = bpy.ops.morph.bake_stack.poll()
                live.evaluate_all(force=True)
                scene.frame_start, scene.frame_end = 1, 2
                bpy.ops.render.render(animation=True)
            json.dump(report, open({out!r}, "w"))
        """), timeout=300)
        self.assertEqual(proc.returncode, 0, proc.stdout[-2000:] + proc.stderr[-3000:])
        self.assertEqual(tracebacks(proc.stderr), [])
        report = json.load(open(out))
        for mode, word in (("linked", "read-only"), ("override", "override")):
            seen = report[mode]
            for name in KIND_OBJECTS:
                self.assertEqual((seen[f"{name}:library"], seen[f"{name}:override"]),
                                 (mode == "linked", mode == "override"), name)
                self.assertIn(word, (seen[f"{name}:status"] or "").lower(), f"{mode} {name}")
                self.assertFalse(seen[f"{name}:can add"], f"{mode} {name}")
                self.assertFalse(seen[f"{name}:can bake"], f"{mode} {name}")
                for frame in (1, 12, LAST_FRAME, 2):
                    got = np.array(seen[f"{name}:{frame}"]).reshape(-1, 3)
                    self.assertClose(got, saved[(name, 5)], atol=EXACT,
                                     msg=f"{mode} {name} frame {frame}: the saved state")


# -- the mesh changed under a bound deformer --------------------------------------------
def edit_add_vertices(obj):
    """Subdivide every edge in Edit Mode (an operator): new vertices are appended."""
    activate(obj)
    bpy.ops.object.mode_set(mode='EDIT')
    bpy.ops.mesh.select_all(action='SELECT')
    bpy.ops.mesh.subdivide(number_cuts=1)
    bpy.ops.object.mode_set(mode='OBJECT')


def edit_remove_vertices(obj, every=5):
    """Delete every ``every``-th vertex with bmesh in Edit Mode."""
    activate(obj)
    bpy.ops.object.mode_set(mode='EDIT')
    bm = bmesh.from_edit_mesh(obj.data)
    bm.verts.ensure_lookup_table()
    bmesh.ops.delete(bm, geom=[bm.verts[i] for i in range(0, len(bm.verts), every)],
                     context='VERTS')
    bmesh.update_edit_mesh(obj.data)
    bpy.ops.object.mode_set(mode='OBJECT')


def twin(obj, name):
    """A plain copy of the mesh object (no shape keys, no stack) at the same place."""
    copy = bpy.data.objects.new(name, obj.data.copy())
    if copy.data.shape_keys is not None:
        raise AssertionError("twin() copies a mesh without shape keys")
    copy.matrix_world = obj.matrix_world
    bpy.context.scene.collection.objects.link(copy)
    return copy


#: kind -> (mesh maker, builder on the object, pointer naming its control object)
BOUND_KINDS = {
    'FFD': (column, build_ffd, "lattice_object"),
    'GRID2D': (sheet, build_grid2d, "grid_object"),
    'POLYLINE': (strip, build_polyline, "curve_object"),
}


class TestMeshChangedUnderBoundDeformer(MorphTestCase):
    """Item 7: vertices added or removed in Edit Mode under bound deformers. A Warp is
    bound to the vertex count: it reports "Needs rebind" and shows the rest shape until
    Bind. FFD, 2D grid and polyline bind their mesh side to the current rest shape
    (documented in kinds.py): they rebind by themselves, matching a deformer freshly
    added to the edited mesh. The rest shape is never written, nothing raises."""

    def test_warp_reports_needs_rebind_then_binds(self):
        for edit in (edit_add_vertices, edit_remove_vertices):
            with self.subTest(edit=edit.__name__), captured_stderr() as cap:
                self.scene = reset_scene()
                obj = sheet("W")
                plain = twin(obj, "Plain")
                build_warp(obj)
                self.scene.frame_set(12)
                before = len(obj.data.vertices)
                self.assertNotClose(evaluated_positions(obj), rest_positions(obj))
                edit(obj)
                edit(plain)
                self.scene.frame_set(13)
                n = len(obj.data.vertices)
                self.assertNotEqual(n, before)
                d = obj.morph.deformers[0]
                self.assertIn(f"bound to {before} vertices", live().status(obj, d) or "")
                self.assertIn("rebind", live().status(obj) or "")
                np.testing.assert_array_equal(rest_positions(obj), rest_positions(plain),
                                              "the rest shape is the edited mesh")
                self.assertClose(evaluated_positions(obj), rest_positions(obj), atol=EXACT,
                                 msg="the rest shape is shown until Bind")
                activate(obj)
                self.assertEqual(bpy.ops.morph.bind_deformer(), {'FINISHED'})
                self.assertIsNone(live().status(obj, d))
                self.assertNotClose(evaluated_positions(obj), rest_positions(obj))
            self.assertEqual(tracebacks(cap.text), [])

    def test_ffd_grid_and_polyline_rebind_to_the_edited_mesh(self):
        for kind, (make, build, pointer) in BOUND_KINDS.items():
            for edit in (edit_add_vertices, edit_remove_vertices):
                with self.subTest(kind=kind, edit=edit.__name__), captured_stderr() as cap:
                    self.scene = reset_scene()
                    obj = make("A")
                    plain = twin(obj, "B")
                    activate(obj)
                    build(obj)
                    self.scene.frame_set(12)
                    before = evaluated_positions(obj)
                    edit(obj)
                    edit(plain)
                    np.testing.assert_array_equal(rest_positions(obj), rest_positions(plain),
                                                  "the rest shape is the edited mesh")
                    # A fresh deformer on the edited copy, on the same control object as
                    # it was when the original was bound (frame 1: the polyline binds to
                    # the curve as it is when picked).
                    self.scene.frame_set(1)
                    activate(plain)
                    fresh = add_deformer(kind)
                    setattr(fresh, pointer, getattr(obj.morph.deformers[0], pointer))
                    for frame in (12, 1, LAST_FRAME):
                        self.scene.frame_set(frame)
                        self.assertIsNone(live().status(obj), f"{kind} frame {frame}")
                        self.assertClose(evaluated_positions(obj), evaluated_positions(plain),
                                         atol=EXACT, msg=f"{kind} frame {frame}")
                    self.assertNotEqual(len(before), len(evaluated_positions(obj)))
                self.assertEqual(tracebacks(cap.text), [])

    def test_applying_a_subdivision_modifier_is_refused_and_changes_nothing(self):
        obj = sheet("S")
        build_warp(obj)
        self.scene.frame_set(12)
        shown = evaluated_positions(obj)
        rest = rest_positions(obj)
        obj.modifiers.new("Subdivision", 'SUBSURF').levels = 1
        with captured_stderr() as cap:
            activate(obj)
            # Blender refuses: the mesh has shape keys (Morph's live key among them).
            with self.assertRaises(RuntimeError) as caught:
                bpy.ops.object.modifier_apply(modifier="Subdivision")
            self.assertIn("shape keys", str(caught.exception))
            obj.modifiers.remove(obj.modifiers["Subdivision"])
            self.scene.frame_set(12)
        self.assertEqual(tracebacks(cap.text), [])
        np.testing.assert_array_equal(rest_positions(obj), rest)
        self.assertClose(evaluated_positions(obj), shown, atol=EXACT)

    def test_convert_to_mesh_with_a_bound_warp_is_reported(self):
        obj = sheet("C")
        build_warp(obj)
        obj.modifiers.new("Subdivision", 'SUBSURF').levels = 1
        self.scene.frame_set(12)
        with captured_stderr() as cap:
            activate(obj)
            self.assertEqual(bpy.ops.object.convert(target='MESH'), {'FINISHED'})
            obj = bpy.data.objects["C"]
            self.scene.frame_set(13)
        self.assertEqual(tracebacks(cap.text), [])
        self.assertIn("switched off", live().status(obj) or "")

    def test_convert_to_mesh_keeps_what_was_shown_or_says_why(self):
        obj = column("C")
        add_deformer('TWIST', twist_factor=0.8)
        obj.modifiers.new("Subdivision", 'SUBSURF').levels = 1
        settle()
        shown = evaluated_positions(obj)
        activate(obj)
        self.assertEqual(bpy.ops.object.convert(target='MESH'), {'FINISHED'})
        obj = bpy.data.objects["C"]
        settle()
        self.assertClose(evaluated_positions(obj), shown, atol=1e-5,
                         msg="Convert to Mesh changed the shape")
        self.assertIn("switched off", live().status(obj) or "")
        self.assertFalse(obj.morph.enabled)
        self.scene.frame_set(5)
        self.assertIn("switched off", live().status(obj) or "", "the message stays")
        # Switched on again, the stack deforms the converted mesh (as the user asked).
        obj.morph.enabled = True
        settle()
        self.assertIsNone(live().status(obj))
        self.assertNotClose(evaluated_positions(obj), shown)

    def test_deleting_all_shape_keys_rebuilds_the_live_key(self):
        obj = column("D")
        add_deformer('TWIST', twist_factor=0.8)
        settle()
        shown = evaluated_positions(obj)
        activate(obj)
        self.assertEqual(bpy.ops.object.shape_key_remove(all=True, apply_mix=False),
                         {'FINISHED'})
        settle()
        self.assertTrue(obj.morph.enabled)
        self.assertClose(evaluated_positions(obj), shown, atol=1e-5)


class TestLoadScript(MorphTestCase):
    """Item 8: bench/load.py's functions at tiny sizes (the script works; its figures are
    measurements, printed by the script, not checked here)."""

    def test_load_and_memory_functions_at_tiny_size(self):
        from bench import load
        memory = load.run_memory(vertices=400, frames=4)
        self.assertEqual(memory["result"], ['FINISHED'])
        self.assertEqual(memory["baked_keys"], 4)
        self.assertEqual(memory["problems"], [])
        self.assertEqual(memory["tracebacks"], [])
        self.assertEqual(memory["shape_keys_bytes"], 4 * memory["vertices"] * 12)
        self.assertGreater(memory["frame_arrays_bytes"], memory["vertices"] * 12,
                           "one evaluation's arrays are traced")
        self.assertGreater(memory["peak_after"], 0)
        result = load.run_load(objects=2, vertices=64, frames=3)
        self.assertEqual((result["objects"], result["frames"]), (2, 3))
        self.assertEqual((len(result["with_ms"]), len(result["without_ms"])), (3, 3))
        self.assertEqual(result["problems"], {})
        self.assertEqual(result["tracebacks"], [])
        objs = [o for o in bpy.data.objects if o.type == 'MESH' and o.name.startswith("Load.")]
        self.assertEqual(len(objs), 2)
        self.assertEqual([d.kind for d in objs[0].morph.deformers], ['FFD', 'TWIST', 'TAPER'])
        bpy.context.scene.frame_set(50)
        self.assertNotClose(evaluated_positions(objs[0]), rest_positions(objs[0]))
        load.print_memory(memory)
        load.print_load(result)
