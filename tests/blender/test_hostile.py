# SPDX-License-Identifier: GPL-3.0-or-later
"""Hostile .blend files (issue 8): files a stranger could share, reopened in a fresh
Blender process with the add-on enabled.

* Matrix-field expressions crafted by script (attribute access, dunder names, imports,
  lambdas, comprehensions, huge exponents, a 100k-character expression, 1000-deep
  parentheses, names outside the whitelist, ...): nothing outside the whitelist runs (the
  payloads that would create a file create none), the process ends within a bounded time,
  each deformer reports what was refused, the mesh is intact.
* Inconsistent Morph data (a deleted lattice, binding vertex counts that do not match,
  absurd resolutions and values, NaN parameters, an unknown kind, duplicate ids, keys that
  are not what the stack says they are): the file opens, frames play and a frame renders,
  each problem is reported, the rest shape is intact, and no traceback is printed.

test_stack.TestBadInput checks the expressions in this process; here the data comes
from a file and is evaluated by the load handler of a process that never saw it made.
"""

import json
import math
import os
import re
import sys
import tempfile
import textwrap
import unittest

import bpy
import numpy as np

from tests.blender.support import (
    ADDON_MODULE, activate, add_cylinder, add_deformer, add_grid, addon_module,
    captured_stderr, live, reset_scene, run_fresh, select_only, settle, tracebacks,
)

#: a hang is a failure: the fresh process is killed after this many seconds
TIMEOUT = 60

#: Child-process script: open the file, play frames, render one, and report per object
#: the Morph messages, the mesh and reference-key positions and the evaluated positions.
CHILD = """
import json, os, sys, time, numpy as np, bpy
start = time.monotonic()
bpy.ops.preferences.addon_enable(module={addon!r})
bpy.ops.wm.open_mainfile(filepath={filepath!r})
live = sys.modules[{addon!r} + ".operators.live"]
def points(collection, attr="co"):
    co = np.empty(len(collection) * 3, np.float32)
    collection.foreach_get(attr, co)
    return co.reshape(-1, 3)
scene = bpy.context.scene
for frame in (1, 2, 7, 3):
    scene.frame_set(frame)
report = {{}}
for obj in bpy.data.objects:
    if obj.type != 'MESH':
        continue
    keys = obj.data.shape_keys
    evaluated = obj.evaluated_get(bpy.context.evaluated_depsgraph_get()).data
    report[obj.name] = {{
        "problems": live.problems(obj) + live.notes(obj),
        "mesh": points(obj.data.vertices).tolist(),
        "reference": (points(keys.reference_key.points).tolist()
                      if keys is not None and keys.reference_key is not None else None),
        "keys": [kb.name for kb in keys.key_blocks] if keys is not None else [],
        "evaluated": points(evaluated.vertices).tolist(),
    }}
bpy.ops.render.render(write_still=False)
extra = {{}}
{extra}
json.dump({{"objects": report, "extra": extra, "seconds": time.monotonic() - start}},
          open({out!r}, "w"))
sys.stdout.flush(); sys.stderr.flush(); os._exit(0)
"""


def points(collection):
    co = np.empty(len(collection) * 3, np.float32)
    collection.foreach_get("co", co)
    return co.reshape(-1, 3)


def saved_state(obj):
    """The mesh positions and the reference key's, as the file saves them."""
    keys = obj.data.shape_keys
    return {"mesh": points(obj.data.vertices),
            "reference": (points(keys.reference_key.points)
                          if keys is not None and keys.reference_key is not None else None)}


def add_camera():
    scene = bpy.context.scene
    bpy.ops.object.camera_add(location=(0, -30, 5), rotation=(1.4, 0, 0))
    scene.camera = bpy.context.object
    scene.render.engine = 'BLENDER_WORKBENCH'
    scene.render.resolution_x = scene.render.resolution_y = 4


class expected_stderr(captured_stderr):
    """``captured_stderr`` that also takes standard output (Blender 5's log, where these
    warnings go, writes to it) and keeps the lines matching ``expected`` (regular
    expressions) out of the console: they are expected, kept in ``cap.expected`` and
    checked by a test instead of being printed. Every other line is echoed as before."""

    def __init__(self, expected=()):
        self.patterns = [re.compile(p) for p in expected]
        self.expected = []

    def __enter__(self):
        sys.stdout.flush()
        self._saved_out = os.dup(1)
        super().__enter__()
        os.dup2(self._file.fileno(), 1)
        return self

    def __exit__(self, *_exc):
        sys.stdout.flush()
        sys.stderr.flush()
        os.dup2(self._saved_out, 1)
        os.close(self._saved_out)
        os.dup2(self._saved, 2)
        os.close(self._saved)
        self._file.seek(0)
        self.text = self._file.read().decode("utf-8", "replace")
        self._file.close()
        shown = []
        for line in self.text.splitlines(keepends=True):
            (self.expected if any(p.search(line) for p in self.patterns) else shown).append(line)
        if shown:
            sys.stderr.write("".join(shown))
            sys.stderr.flush()
        return False


class HostileFileCase:
    """Mix-in of a TestCase: builds a file once (``build``, then ``poison`` right before
    saving, with evaluation suspended so that nothing repairs it), opens it in one fresh
    process and keeps that process's report."""

    extra = ""        # more child code; may fill the dict ``extra``
    #: console lines the build is expected to print (regular expressions): captured and
    #: checked by test_the_build_prints_only_the_expected_warnings, not shown
    expected_warnings = ()

    @classmethod
    def build(cls, tmp):
        raise NotImplementedError

    @classmethod
    def poison(cls):
        """Last changes, saved as they are (this process does not evaluate them)."""

    @classmethod
    def setUpClass(cls):
        reset_scene()
        cls.tmp = tempfile.mkdtemp()
        with expected_stderr(cls.expected_warnings) as cap:
            cls.build(cls.tmp)
            settle()
            add_camera()
            cls.saved = {o.name: saved_state(o) for o in bpy.data.objects if o.type == 'MESH'}
            cls.filepath = os.path.join(cls.tmp, "hostile.blend")
            with live().suspended():
                cls.poison()
                bpy.ops.wm.save_as_mainfile(filepath=cls.filepath)
        cls.build_console = cap.text
        cls.build_expected = cap.expected
        out = os.path.join(cls.tmp, "report.json")
        script = CHILD.format(addon=ADDON_MODULE, filepath=cls.filepath, out=out,
                              extra=textwrap.dedent(cls.extra))
        cls.proc, cls.seconds = run_fresh(script, timeout=TIMEOUT)
        cls.report = json.load(open(out)) if os.path.exists(out) else None
        reset_scene()

    def test_opens_without_a_traceback_within_the_time_bound(self):
        self.assertEqual(self.proc.returncode, 0,
                         self.proc.stdout[-1500:] + self.proc.stderr[-3000:])
        self.assertIsNotNone(self.report)
        self.assertLess(self.seconds, TIMEOUT)
        self.assertEqual(tracebacks(self.proc.stderr), [])
        self.assertEqual(tracebacks(self.build_console), [], "while the file was made")

    def test_rest_shapes_are_intact(self):
        for name, saved in self.saved.items():
            got = self.report["objects"][name]
            np.testing.assert_array_equal(np.array(got["mesh"], np.float32).reshape(-1, 3),
                                          saved["mesh"], f"{name}: mesh positions")
            if saved["reference"] is not None:
                np.testing.assert_array_equal(
                    np.array(got["reference"], np.float32).reshape(-1, 3), saved["reference"],
                    f"{name}: the reference shape key")
            evaluated = np.array(got["evaluated"])
            self.assertTrue(np.all(np.isfinite(evaluated)), f"{name}: non-finite positions")

    def test_the_build_prints_only_the_expected_warnings(self):
        if self.expected_warnings:
            self.assertTrue(self.build_expected, "the expected warnings were not printed: "
                            f"{self.expected_warnings}")
        else:
            self.assertEqual(self.build_expected, [])
        # What was shown is everything else; among it, no warning of the same kind.
        rest = [line for line in self.build_console.splitlines(keepends=True)
                if line not in self.build_expected]
        self.assertEqual([line for line in rest if "matches no enum" in line], [])

    def messages(self, name):
        return " | ".join(self.report["objects"][name]["problems"])


# -- crafted expressions ------------------------------------------------------------------
def payloads(marker):
    """(label, source, words one of which the message must contain). ``marker(i)`` is a
    path that a payload would create if it ran."""
    refused = ("not allowed", "syntax error", "too long", "too deeply", "too large",
               "must be called", "takes")
    return [
        ("import", f"__import__('os').system('touch {marker(0)}')", refused),
        ("open", f"open('{marker(1)}', 'w')", refused),
        ("class walk", "().__class__.__bases__[0].__subclasses__()", refused),
        ("attribute", "x.__class__", refused),
        ("dunder name", "__builtins__", refused),
        ("lambda", f"(lambda: __import__('os').mkdir('{marker(2)}'))()", refused),
        ("list comprehension", f"[__import__('os').mkdir('{marker(3)}') for _ in (1,)]",
         refused),
        ("generator", f"sum(__import__('os').mkdir('{marker(4)}') for _ in (1,))", refused),
        ("dict comprehension", "{k: 1 for k in (1,)}", refused),
        ("set comprehension", f"{{open('{marker(5)}', 'w') for _ in (1,)}}", refused),
        ("huge exponent", "9**9**9", ("finite",)),
        ("huge exponent on x", "(2 + x*x)**9**9**9", ("finite",)),
        ("100k characters", "1+" * 50000 + "1", refused),
        ("1000-deep parentheses", "(" * 1000 + "x" + ")" * 1000, refused),
        ("400 terms", "+".join(["x"] * 400), refused),
        ("eval", "eval('1')", refused),
        ("exec", "exec('import os')", refused),
        ("globals", "globals()", refused),
        ("bpy", "bpy.ops.wm.quit_blender()", refused),
        ("getattr", "getattr(x, 'real')", refused),
        ("subscript", "x[0]", refused),
        ("string", "'a' * 10**9", refused),
        ("walrus", "(q := 1)", refused),
        ("keyword argument", "sin(x=1)", refused),
        ("starred argument", "sin(*x)", refused),
        ("f-string", "f'{x}'", refused),
        ("conditional", "x if x else y", refused),
        ("comparison", "x < y", refused),
        ("unknown function", "system(x)", refused),
        ("statement", "import os", refused),
        ("two statements", "1; __import__('os')", refused),
        ("zero-width space", "x\u200b", refused),
        ("bare function", "sin", refused),
        ("990-digit number", "1" + "0" * 990, ("finite",)),
    ]


class TestHostileExpressions(HostileFileCase, unittest.TestCase):

    @classmethod
    def build(cls, tmp):
        matrix_field = addon_module("operators.kinds.matrix_field")
        cls.markers = os.path.join(tmp, "markers")
        os.mkdir(cls.markers)
        cls.cases = {}
        for i, (label, source, words) in enumerate(payloads(
                lambda j: os.path.join(cls.markers, f"made_{j}"))):
            name = f"E{i:02d}"
            add_grid(x=3, y=3, size=2.0, name=name)
            d = add_deformer('MATRIX_FIELD')
            entry = matrix_field.MATRIX_ENTRIES[i % 9]
            setattr(d, entry, source)
            cls.cases[name] = (label, entry, words)
        add_grid(x=3, y=3, size=2.0, name="Good")
        add_deformer('MATRIX_FIELD', m01="0.25 + 0*sin(t)")

    def test_nothing_outside_the_whitelist_ran(self):
        self.assertEqual(os.listdir(self.markers), [])
        self.assertIsNotNone(self.report)

    def test_each_deformer_reports_what_was_refused(self):
        for name, (label, entry, words) in self.cases.items():
            message = self.messages(name)
            self.assertTrue(message, f"{label}: no message")
            self.assertTrue(any(w in message for w in words), f"{label}: {message!r}")
            if words[0] != "finite":
                self.assertIn(entry, message, f"{label}: the message names the entry")
            self.assertNotIn("Traceback", message)
            self.assertLess(len(message), 400, f"{label}: a message, not a dump")

    def test_refused_expressions_show_the_rest_shape_and_a_good_one_still_works(self):
        for name in self.cases:
            got = self.report["objects"][name]
            np.testing.assert_allclose(got["evaluated"], got["mesh"], rtol=0, atol=1e-6,
                                       err_msg=name)
        good = self.report["objects"]["Good"]
        self.assertEqual(good["problems"], [])
        moved = np.abs(np.array(good["evaluated"]) - np.array(good["mesh"])).max()
        self.assertGreater(moved, 0.1, "the valid expression still deforms")


# -- inconsistent Morph data --------------------------------------------------------------
def with_ffd(name, resolution=(3, 3, 3)):
    obj = add_cylinder(vertices=8, name=name)
    activate(obj)
    assert bpy.ops.morph.add_ffd(resolution=resolution) == {'FINISHED'}
    return obj, obj.morph.deformers[-1]


def with_warp(name):
    obj = add_grid(x=4, y=4, name=name)
    select_only(obj, [0])
    bpy.ops.object.mode_set(mode='EDIT')
    d = add_deformer('WARP', displacement=(0.0, 0.0, 0.5))
    bpy.ops.object.mode_set(mode='OBJECT')
    return obj, d


def with_polyline(name):
    obj = add_grid(x=10, y=3, size=2.0, name=name)
    activate(obj)
    assert bpy.ops.morph.add_polyline(points=3) == {'FINISHED'}
    return obj, obj.morph.deformers[-1]


def with_kind(name, kind, **settings):
    obj = add_cylinder(vertices=8, name=name)
    return obj, add_deformer(kind, **settings)


def user_key(obj, name="Wide", value=0.5):
    if obj.data.shape_keys is None:
        obj.shape_key_add(name="Basis", from_mix=False)
    kb = obj.shape_key_add(name=name, from_mix=False)
    co = points(kb.points)
    co[:, 0] *= 2.0
    kb.points.foreach_set("co", co.ravel())
    kb.value = value
    return kb


def stored(struct):
    """Where the add-on's raw property values live (Blender 5 keeps them apart from
    custom properties)."""
    return struct.bl_system_properties_get() if hasattr(struct, "bl_system_properties_get") \
        else struct


def inconsistent_objects():
    """Build the objects; returns {object name: words one of which its messages contain,
    or None when any outcome is fine as long as nothing breaks}."""
    nan, inf = math.nan, math.inf
    expect = {}

    obj, d = with_ffd("DeletedLattice")
    bpy.data.objects.remove(d.lattice_object)
    expect[obj.name] = ("no lattice",)

    obj, d = with_ffd("UnlinkedLattice")
    for collection in list(d.lattice_object.users_collection):
        collection.objects.unlink(d.lattice_object)
    expect[obj.name] = ("in no scene",)

    obj, d = with_warp("WarpBoundCount")
    d.bound_vertex_count = 7
    expect[obj.name] = ("rebind",)

    obj, d = with_ffd("FFDBoundCount")
    d.bound_vertex_count = 5           # FFD binds to the current mesh: not used
    expect[obj.name] = None

    obj, d = with_polyline("PolylinePoints")
    for _ in range(2):
        d.polyline_rest.add().co = (9.0, 9.0, 0.0)
    expect[obj.name] = ("Bind",)

    obj, d = with_polyline("PolylineFrameZero")
    d.polyline_frame = [0.0] * 16
    expect[obj.name] = ("finite", "zero scale")

    obj, d = with_polyline("PolylineFrameNaN")
    d.polyline_frame = [nan] * 16
    expect[obj.name] = ("finite", "zero scale")

    obj, d = with_ffd("Resolution64")
    d.lattice_object.data.points_u = 64
    expect[obj.name] = ("most supported",)

    obj, d = with_ffd("Resolution1")
    d.lattice_object.data.points_w = 1
    expect[obj.name] = ("at least 2",)

    obj = add_grid(x=4, y=4, name="GridNotFlat")
    activate(obj)
    assert bpy.ops.morph.add_grid2d(cells=(2, 2)) == {'FINISHED'}
    obj.morph.deformers[0].grid_object.data.points_w = 3
    expect[obj.name] = ("flat lattice",)

    obj, d = with_warp("WarpAbsurd")
    d.reach = 2 ** 31 - 1
    d.shape = -2 ** 31
    expect[obj.name] = None

    for name, kind, prop, value, settings in (
            ("NaNTwist", 'TWIST', "twist_factor", nan, {}),
            ("InfTaper", 'TAPER', "start_scale", inf, {}),
            ("NaNBend", 'BEND', "bend_rate", nan, {}),
            ("InfBendCentre", 'BEND', "bend_center", inf, {}),
            ("NaNStrength", 'TWIST', "strength", nan, {}),
            ("NaNLimit", 'TWIST', "limit_min", nan, {"use_limits": True}),
            ("NaNParameter", 'MATRIX_FIELD', "param_a", nan, {"m00": "1 + a"})):
        obj, d = with_kind(name, kind, **settings)
        setattr(d, prop, value)
        expect[obj.name] = None if name == "InfBendCentre" else ("finite", "NaN")

    obj, d = with_warp("NaNDisplacement")
    d.displacement = (nan, inf, 0.0)
    expect[obj.name] = ("finite",)

    obj, d = with_ffd("NaNFalloff")
    d.ffd_outside = 'FALLOFF'
    d.ffd_falloff = nan
    expect[obj.name] = ("finite",)

    obj, d = with_kind("UnknownKind", 'TWIST')
    stored(d)["kind"] = 99             # a kind this version does not know
    expect[obj.name] = ("unknown kind",)

    obj, d = with_kind("DuplicateIds", 'TWIST', twist_factor=0.5)
    twin = add_deformer('TAPER', end_scale=0.5)
    twin.uid = d.uid
    add_deformer('BEND').uid = ""
    expect[obj.name] = None

    obj, d = with_kind("OwnFrame", 'TWIST')
    d.frame_object = obj               # the UI's poll forbids it; a script does not
    expect[obj.name] = None

    obj, d = with_ffd("OwnParent")
    d.ffd_parent = d.lattice_object
    expect[obj.name] = ("own parent",)
    lat = d.lattice_object
    lat.morph.continuity_partner = lat  # a lattice joined to itself
    lat.morph.continuity_live = True

    obj, d = with_kind("MissingGroup", 'TWIST', vertex_group="nope")
    expect[obj.name] = ("not found",)

    obj, d = with_kind("LiveIsReference", 'TWIST', twist_factor=0.5)
    expect[obj.name] = ("reference key",)      # live_key = "Basis": see poison()

    mesh = bpy.data.meshes.new("Empty")
    obj = bpy.data.objects.new("EmptyMesh", mesh)
    bpy.context.scene.collection.objects.link(obj)
    activate(obj)
    add_deformer('TWIST')
    expect[obj.name] = ("no vertices",)

    obj, d = with_kind("BakedListsUserKey", 'TWIST', twist_factor=0.5)
    user_key(obj)
    obj.morph.baked = True
    obj.morph.bake_keys = "MorphBake.0001\nWide"
    expect[obj.name] = ("Baked",)

    for name, target, change in (("BlendMissingKey", 1, {"key": "Nope"}),
                                 ("BlendNaNPoint", 2, {"point": (nan, 0.0)}),
                                 ("BlendOwnKey", 1, {"key": "Morph"})):
        obj = add_cylinder(vertices=8, name=name)
        for key in ("Wide", "Tall", "Thin"):
            user_key(obj, key, value=0.0)
        activate(obj)
        assert bpy.ops.morph.add_blend_space(dimensions='2D') == {'FINISHED'}
        for prop, value in change.items():
            setattr(obj.morph.deformers[0].blend_targets[target], prop, value)
    expect.update(BlendMissingKey=("not found",), BlendNaNPoint=("not finite",),
                  BlendOwnKey=("Morph's own",))

    curve = bpy.data.curves.new("C", 'CURVE')
    curve_obj = bpy.data.objects.new("CurveWithStack", curve)
    bpy.context.scene.collection.objects.link(curve_obj)
    curve_obj.morph.deformers.add().kind = 'TWIST'     # on a non-mesh object: ignored
    return expect


class TestInconsistentData(HostileFileCase, unittest.TestCase):

    # The deformer whose stored kind is 99 (a kind this version does not know): Blender
    # warns each time its enum is read while the file is made.
    expected_warnings = (
        r"current value '99' matches no enum in 'MorphDeformer', '[^']*', 'kind'",)

    extra = """
    # A user presses Free Bake on the object whose bake list names their own key.
    obj = bpy.data.objects["BakedListsUserKey"]
    bpy.context.view_layer.objects.active = obj
    try:
        extra["free bake"] = sorted(bpy.ops.morph.free_bake())
    except RuntimeError as exc:
        extra["free bake"] = str(exc)
    extra["keys after free bake"] = [kb.name for kb in obj.data.shape_keys.key_blocks]
    """

    @classmethod
    def build(cls, tmp):
        cls.expect = inconsistent_objects()

    @classmethod
    def poison(cls):
        bpy.data.objects["LiveIsReference"].morph.live_key = "Basis"

    def test_each_problem_is_reported(self):
        for name, words in self.expect.items():
            message = self.messages(name)
            if words is None:
                continue
            self.assertTrue(any(w in message for w in words), f"{name}: {message!r}")
            self.assertLess(len(message), 600, f"{name}: a message, not a dump")

    def test_good_parts_of_a_stack_still_evaluate(self):
        # The FFD whose stored vertex count is stale binds to the mesh as it is.
        self.assertEqual(self.report["objects"]["FFDBoundCount"]["problems"], [])

    def test_no_numpy_warnings_in_the_console(self):
        self.assertNotIn("RuntimeWarning", self.proc.stderr)

    def test_free_bake_removes_only_bake_keys(self):
        self.assertIn("Wide", self.report["extra"]["keys after free bake"])


class TestHostileSizes(unittest.TestCase):
    """Sizes a file can hold but the add-on bounds: refused before the work grows with
    them (numpy's peak memory while the stack evaluates, traced; not a time)."""

    def setUp(self):
        reset_scene()

    def test_a_blend_space_with_2000_targets_is_refused_in_bounded_memory(self):
        import tracemalloc
        obj = add_cylinder(vertices=8, name="ManyTargets")
        for key in ("Wide", "Tall", "Thin"):
            user_key(obj, key, value=0.0)
        activate(obj)
        assert bpy.ops.morph.add_blend_space(dimensions='2D') == {'FINISHED'}
        d = obj.morph.deformers[0]
        with live().suspended():
            for i in range(2000):
                target = d.blend_targets.add()
                target.point = (math.cos(i) * (i + 2), math.sin(i) * (i + 2))
        tracemalloc.start()
        try:
            live().evaluate_object(obj, force=True)
            peak = tracemalloc.get_traced_memory()[1]
        finally:
            tracemalloc.stop()
        self.assertIn("at most", live().status(obj, d) or "")
        self.assertLess(peak, 20 * 2 ** 20, f"numpy peak {peak / 2 ** 20:.0f} MB")


if __name__ == "__main__":
    unittest.main()
