# SPDX-License-Identifier: GPL-3.0-or-later
"""Trust (issue 12): Morph never overwrites, deletes or NaN-fills a user's data, and its
long or large operations are bounded and reported.

Every scenario compares every user shape key (coordinates, value, relative key, vertex
group, mute, slider range, existence) and the mesh before and after, bit for bit. Where
the scenario comes from a file, the file is saved here and reopened in a fresh process.
"""

import json
import math
import os
import sys
import tempfile
import textwrap
import unittest

import bpy
import numpy as np

from tests.blender.support import (
    ADDON_MODULE, MorphTestCase, activate, add_cylinder, add_deformer, add_grid,
    addon_module, captured_stderr, core, live, reset_scene, run_fresh, settle, tracebacks,
)


class captured_output(captured_stderr):
    """Standard output and error at the descriptor level (Blender prints reports there)."""

    def __enter__(self):
        sys.stdout.flush()
        self._out = tempfile.TemporaryFile(mode="w+b")
        self._saved_out = os.dup(1)
        os.dup2(self._out.fileno(), 1)
        return super().__enter__()

    def __exit__(self, *exc):
        super().__exit__(*exc)
        sys.stdout.flush()
        os.dup2(self._saved_out, 1)
        os.close(self._saved_out)
        self._out.seek(0)
        self.text += self._out.read().decode("utf-8", "replace")
        self._out.close()
        return False


def run_op(op, **props):
    """(result, message): an operator that reports an ERROR raises RuntimeError when
    called from Python; its message is what the user would read."""
    try:
        return op(**props), ""
    except RuntimeError as exc:
        return {'CANCELLED'}, str(exc)


def user_state(obj):
    """Everything of the mesh and its user shape keys (not Morph's), as bytes and values."""
    mesh = obj.data
    co = np.empty(len(mesh.vertices) * 3, np.float32)
    mesh.vertices.foreach_get("co", co)
    state = {"mesh": co.tobytes()}
    keys = mesh.shape_keys
    ours = live().morph_key_names(obj.morph) if live() else set()
    if keys is not None:
        for kb in keys.key_blocks:
            if kb.name in ours:
                continue
            pts = np.empty(len(kb.points) * 3, np.float32)
            kb.points.foreach_get("co", pts)
            state[kb.name] = (pts.tobytes(), kb.value, kb.relative_key.name, kb.vertex_group,
                              kb.mute, kb.slider_min, kb.slider_max)
    return state


def all_keys_finite(obj):
    keys = obj.data.shape_keys
    if keys is None:
        return True
    for kb in keys.key_blocks:
        pts = np.empty(len(kb.points) * 3, np.float32)
        kb.points.foreach_get("co", pts)
        if not np.isfinite(pts).all():
            return False
    return True


def add_user_key(obj, name, value, scale=1.3, relative=None, group=""):
    keys = obj.data.shape_keys
    if keys is None:
        obj.shape_key_add(name="Basis", from_mix=False)
    kb = obj.shape_key_add(name=name, from_mix=False)
    co = np.empty(len(kb.points) * 3, np.float32)
    kb.points.foreach_get("co", co)
    co = co.reshape(-1, 3)
    co[:, 0] *= scale
    kb.points.foreach_set("co", co.ravel())
    kb.value = value
    if relative is not None:
        kb.relative_key = obj.data.shape_keys.key_blocks[relative]
    kb.vertex_group = group
    return kb


#: Child process: open the file with Morph, play frames, report the user state of every
#: mesh object, then run ``extra`` (which may fill ``extra_out``), report again.
CHILD = """
import json, os, sys, numpy as np, bpy
bpy.ops.preferences.addon_enable(module={addon!r})
bpy.ops.wm.open_mainfile(filepath={filepath!r})
live = sys.modules[{addon!r} + ".operators.live"]
def state(obj):
    mesh = obj.data
    co = np.empty(len(mesh.vertices) * 3, np.float32)
    mesh.vertices.foreach_get("co", co)
    out = {{"mesh": co.tobytes().hex()}}
    keys = mesh.shape_keys
    ours = live.morph_key_names(obj.morph)
    finite = True
    if keys is not None:
        for kb in keys.key_blocks:
            pts = np.empty(len(kb.points) * 3, np.float32)
            kb.points.foreach_get("co", pts)
            finite = finite and bool(np.isfinite(pts).all())
            if kb.name in ours:
                continue
            out[kb.name] = [pts.tobytes().hex(), kb.value, kb.relative_key.name,
                            kb.vertex_group, kb.mute, kb.slider_min, kb.slider_max]
    ev = obj.evaluated_get(bpy.context.evaluated_depsgraph_get()).data
    e = np.empty(len(ev.vertices) * 3, np.float32)
    ev.vertices.foreach_get("co", e)
    return {{"user": out, "finite": finite, "evaluated": e.tolist(),
             "problems": live.problems(obj) + live.notes(obj), "live_key": obj.morph.live_key}}
for frame in (1, 3, 2):
    bpy.context.scene.frame_set(frame)
report = {{"before": {{o.name: state(o) for o in bpy.data.objects if o.type == 'MESH'}}}}
extra_out = {{}}
{extra}
report["after"] = {{o.name: state(o) for o in bpy.data.objects if o.type == 'MESH'}}
report["extra"] = extra_out
json.dump(report, open({out!r}, "w"))
sys.stdout.flush(); sys.stderr.flush(); os._exit(0)
"""


def hex_state(state):
    return {k: ([v[0].hex(), *v[1:]] if isinstance(v, tuple) else v.hex())
            for k, v in state.items()}


def run_child(filepath, extra=""):
    tmp = os.path.dirname(filepath)
    out = os.path.join(tmp, "report.json")
    if os.path.exists(out):
        os.remove(out)
    script = CHILD.format(addon=ADDON_MODULE, filepath=filepath, out=out,
                          extra=textwrap.dedent(extra))
    proc, _seconds = run_fresh(script, timeout=120)
    assert os.path.exists(out), proc.stdout[-2000:] + proc.stderr[-4000:]
    return json.load(open(out)), proc


def normalised(state):
    """JSON round trip turns tuples into lists: compare like with like."""
    return json.loads(json.dumps(hex_state(state)))


class TestLiveKeyOwnershipFromFiles(unittest.TestCase):
    """Files whose stack names a key that is not Morph's, reopened in a fresh process."""

    @classmethod
    def setUpClass(cls):
        reset_scene()
        cls.tmp = tempfile.mkdtemp()
        # 1. The live key names the user's "Smile" (value 0.5), with a twist on the stack;
        # "Frown" is relative to Smile with a vertex group.
        a = add_cylinder(vertices=12, depth=2.0, name="Crafted")
        activate(a)
        add_deformer('TWIST', twist_factor=1.0)
        settle()
        g = a.vertex_groups.new(name="half")
        g.add(list(range(0, len(a.data.vertices), 2)), 0.5, 'REPLACE')
        add_user_key(a, "Smile", 0.5)
        add_user_key(a, "Frown", 0.25, scale=0.8, relative="Smile", group="half")
        settle()
        # 2. The same with no deformer at all.
        b = add_cylinder(vertices=10, depth=2.0, location=(4, 0, 0), name="NoDeformer")
        activate(b)
        add_user_key(b, "Smile", 0.5)
        # 3. The live key names the Basis.
        c = add_cylinder(vertices=12, depth=2.0, location=(8, 0, 0), name="NamesBasis")
        activate(c)
        add_deformer('TWIST', twist_factor=0.7)
        settle()
        cls.rest_c = np.array([v.co[:] for v in c.data.vertices])
        # 4. A file from before fingerprints: the stack names the user's key, no record.
        d = add_cylinder(vertices=8, depth=2.0, location=(12, 0, 0), name="Legacy")
        activate(d)
        add_deformer('TWIST', twist_factor=0.4)
        settle()
        add_user_key(d, "Smile", 0.5)
        settle()
        cls.saved = {o.name: user_state(o) for o in (a, b, c, d)}
        with live().suspended():
            a.morph.live_key = "Smile"
            b.morph.live_key = "Smile"
            c.morph.live_key = "Basis"
            d.morph.live_key = "Smile"
            fp = addon_module("operators.ownership").FINGERPRINT_PROP
            del d.data.shape_keys[fp]
            cls.filepath = os.path.join(cls.tmp, "crafted.blend")
            bpy.ops.wm.save_as_mainfile(filepath=cls.filepath)
        cls.report, cls.proc = run_child(cls.filepath, extra="""
            ctx = bpy.context
            for name in ("Crafted", "NoDeformer", "Legacy"):
                obj = bpy.data.objects[name]
                ctx.view_layer.objects.active = obj
                while obj.morph.deformers:
                    bpy.ops.morph.remove_deformer()
                extra_out[name] = [kb.name for kb in obj.data.shape_keys.key_blocks]
            obj = bpy.data.objects["NamesBasis"]
            ctx.view_layer.objects.active = obj
            try:
                extra_out["apply"] = sorted(bpy.ops.morph.apply_stack())
            except RuntimeError as exc:
                extra_out["apply"] = str(exc)
            extra_out["NamesBasis"] = [kb.name for kb in obj.data.shape_keys.key_blocks] \\
                if obj.data.shape_keys else []
        """)
        reset_scene()

    def test_no_traceback(self):
        self.assertEqual(self.proc.returncode, 0, self.proc.stderr[-3000:])
        self.assertEqual(tracebacks(self.proc.stderr), [])

    def test_user_keys_untouched_on_open_and_after_removing_the_deformer(self):
        for name in ("Crafted", "NoDeformer", "Legacy"):
            want = normalised(self.saved[name])
            for when in ("before", "after"):
                got = self.report[when][name]["user"]
                self.assertEqual(sorted(got), sorted(want), f"{name} {when}: the same keys")
                for key in want:
                    self.assertEqual(got[key], want[key], f"{name} {when}: '{key}' changed")
                self.assertTrue(self.report[when][name]["finite"])
            self.assertIn("Smile", self.report["extra"][name])

    def test_the_stack_says_what_it_found(self):
        message = " | ".join(self.report["before"]["Crafted"]["problems"])
        self.assertIn("'Smile'", message)
        self.assertIn("untouched", message)
        self.assertNotEqual(self.report["before"]["Crafted"]["live_key"], "Smile")

    def test_crafted_basis_is_not_deformed_twice(self):
        got = np.array(self.report["before"]["NamesBasis"]["evaluated"]).reshape(-1, 3)
        twist = core("global_deform").twist(self.rest_c, 0.7)
        np.testing.assert_allclose(got, twist, atol=2e-5)
        self.assertIn("reference key", " | ".join(self.report["before"]["NamesBasis"]["problems"]))
        self.assertEqual(self.report["before"]["NamesBasis"]["user"]["Basis"],
                         normalised(self.saved["NamesBasis"])["Basis"])

    def test_apply_runs_after_the_claim_was_settled(self):
        self.assertEqual(self.report["extra"]["apply"], ["FINISHED"])
        got = np.array(self.report["after"]["NamesBasis"]["evaluated"]).reshape(-1, 3)
        np.testing.assert_allclose(got, core("global_deform").twist(self.rest_c, 0.7), atol=2e-5)


class TestScriptsThatReplaceTheLiveKey(MorphTestCase):

    def test_a_key_added_after_the_live_key_was_removed_is_never_adopted(self):
        for attempt in range(10):
            reset_scene()
            obj = add_cylinder(vertices=12, depth=2.0)
            activate(obj)
            d = add_deformer('TWIST', twist_factor=1.0)
            settle()
            keys = obj.data.shape_keys
            obj.shape_key_remove(keys.key_blocks["Morph"])
            mine = obj.shape_key_add(name="Mine", from_mix=False)
            mine.value = 0.3
            before = user_state(obj)
            d.twist_factor = 0.5 + attempt * 0.01
            settle()
            self.assertEqual(user_state(obj), before, f"attempt {attempt}")
            self.assertNotEqual(obj.morph.live_key, "Mine")
            bpy.ops.morph.remove_deformer()
            settle()
            self.assertIn("Mine", obj.data.shape_keys.key_blocks)
            self.assertEqual(user_state(obj), before, f"attempt {attempt}: after removal")

    def test_a_key_named_like_the_live_key_is_never_adopted(self):
        obj = add_cylinder(vertices=12, depth=2.0)
        activate(obj)
        d = add_deformer('TWIST', twist_factor=1.0)
        settle()
        obj.shape_key_remove(obj.data.shape_keys.key_blocks["Morph"])
        mine = add_user_key(obj, "Morph", 0.4)
        before = user_state(obj)
        before["Morph"] = (before.get("Morph") or ())
        co = np.empty(len(mine.points) * 3, np.float32)
        mine.points.foreach_get("co", co)
        d.twist_factor = 0.3
        settle()
        after = np.empty(len(mine.points) * 3, np.float32)
        obj.data.shape_keys.key_blocks["Morph"].points.foreach_get("co", after)
        np.testing.assert_array_equal(after, co)
        self.assertEqual(obj.data.shape_keys.key_blocks["Morph"].value, np.float32(0.4))
        self.assertNotEqual(obj.morph.live_key, "Morph")
        self.assertIn("untouched", live().status(obj))

    def test_renamed_live_key_is_still_followed(self):
        obj = add_cylinder(vertices=12, depth=2.0)
        activate(obj)
        d = add_deformer('TWIST', twist_factor=1.0)
        settle()
        obj.data.shape_keys.key_blocks["Morph"].name = "Result"
        d.twist_factor = 0.4
        settle()
        self.assertEqual(obj.morph.live_key, "Result")
        self.assertEqual([kb.name for kb in obj.data.shape_keys.key_blocks], ["Basis", "Result"])


class TestFingerprintReferenceRows(MorphTestCase):
    """The live key's fingerprint compares a write with the reference's sampled rows,
    kept while the reference is the same array: the same fingerprint as gathering them."""

    def test_kept_rows_give_the_same_fingerprint(self):
        own = addon_module("operators.ownership")
        r = np.random.default_rng(3)
        for n in (10, 17, 5000, 70001):
            ref = r.standard_normal((n, 3)).astype(np.float32)
            co = ref.copy()
            co[r.choice(n, min(n, 40), replace=False)] += 1.0
            with self.subTest(n=n):
                self.assertEqual(own.fingerprint(co, ref, own.reference_rows(ref)),
                                 own.fingerprint(co, ref))

    def test_the_cache_keeps_them_for_its_reference_only(self):
        obj = add_grid(40, 40)
        activate(obj)
        d = add_deformer('TWIST', twist_factor=1.0)
        scene = bpy.context.scene
        for frame, value in ((1, 0.0), (10, 2.0)):
            d.twist_factor = value
            obj.keyframe_insert(d.path_from_id("twist_factor"), frame=frame)
        scene.frame_set(2)
        scene.frame_set(3)
        cache = live()._caches[live().object_key(obj)]
        ref = cache.reference
        self.assertFalse(ref.flags.writeable)       # never changed in place
        rows = cache.reference_rows()
        scene.frame_set(4)                          # an animated frame: the same reference
        self.assertIs(cache.reference, ref)
        self.assertIs(cache.reference_rows(), rows)
        own = addon_module("operators.ownership")
        np.testing.assert_array_equal(rows, own.reference_rows(ref))
        # the Basis edited: a new reference, new rows
        obj.data.shape_keys.reference_key.data[0].co.z += 0.25
        live().invalidate(obj)
        scene.frame_set(5)
        self.assertIsNot(cache.reference, ref)
        np.testing.assert_array_equal(cache.reference_rows(),
                                      own.reference_rows(cache.reference))
        kb = obj.data.shape_keys.key_blocks[obj.morph.live_key]
        self.assertEqual(live().live_key(obj), kb)   # the write is still proven Morph's


class TestFiniteOrNothing(MorphTestCase):

    def setUp(self):
        super().setUp()
        self.obj = add_cylinder(vertices=12, depth=2.0)
        activate(self.obj)

    def test_nan_mask_weight_is_reported_and_never_written(self):
        obj = self.obj
        g = obj.vertex_groups.new(name="mask")
        g.add([0, 1, 2], 1.0, 'REPLACE')
        add_user_key(obj, "Wide", 0.0)
        d = add_deformer('TWIST', twist_factor=1.0, vertex_group="mask")
        settle()
        # A script writes a NaN weight (the UI clamps; the data does not).
        obj.data.vertices[1].groups[0].weight = float("nan")
        live().invalidate(obj)
        d.twist_factor = 0.9
        settle()
        message = d.status
        self.assertIn("'mask'", message)
        self.assertIn("1 vertices", message)
        self.assertIn(obj.name, message)
        self.assertTrue(all_keys_finite(obj))
        before = user_state(obj)
        self.assertEqual(run_op(bpy.ops.morph.apply_stack)[0], {'CANCELLED'})
        self.assertEqual(user_state(obj), before)
        self.assertEqual(run_op(bpy.ops.morph.bake_stack, frame_start=1, frame_end=2)[0],
                         {'CANCELLED'})
        self.assertFalse([kb for kb in obj.data.shape_keys.key_blocks
                          if kb.name.startswith("MorphBake")])

    def test_nan_shape_key_value_is_named(self):
        obj = self.obj
        add_deformer('TWIST', twist_factor=1.0)
        kb = add_user_key(obj, "Wide", 0.5)
        settle()
        good = np.array(live().live_key(obj).points[3].co[:])
        kb.value = float("nan") if math.isnan(float("nan")) else 0
        settle()
        if math.isnan(kb.value):            # Blender may clamp it; when it does not:
            self.assertIn("'Wide'", live().status(obj))
            self.assertIn("not a number", live().status(obj))
        self.assertTrue(all_keys_finite(obj))
        np.testing.assert_array_equal(np.array(live().live_key(obj).points[3].co[:]), good)

    def test_nan_frame_object_is_named(self):
        obj = self.obj
        bpy.ops.object.empty_add(location=(0, 0, 0))
        empty = bpy.context.object
        empty.name = "Frame"
        activate(obj)
        d = add_deformer('TWIST', twist_factor=1.0, frame_object=empty)
        settle()
        empty.location.x = float("nan")
        settle()
        self.assertIn("'Frame'", d.status)
        self.assertIn("not a number", d.status)
        self.assertTrue(all_keys_finite(obj))


class TestBoundedTimeAndMemory(MorphTestCase):

    def test_refused_expression_is_parsed_once(self):
        obj = add_cylinder(vertices=8, depth=2.0)
        activate(obj)
        expr = core("expr")
        calls = []
        real = expr.compile_matrix

        def counting(*args, **kwargs):
            calls.append(1)
            return real(*args, **kwargs)

        expr.compile_matrix = counting
        try:
            d = add_deformer('MATRIX_FIELD')
            d.m00 = "__import__('os')"
            for k in range(5):
                d.param_a = k           # re-evaluates: the refused text is not parsed again
                settle()
        finally:
            expr.compile_matrix = real
        self.assertTrue(d.status)
        self.assertLessEqual(len(calls), 1)

    def test_long_entry_is_refused_by_length(self):
        obj = add_cylinder(vertices=8, depth=2.0)
        activate(obj)
        d = add_deformer('MATRIX_FIELD')
        d.m11 = "1+" * 5000 + "1"
        settle()
        self.assertIn("too long", d.status)
        self.assertIn("10,001", d.status)

    def test_bake_over_budget_is_refused_with_its_size(self):
        obj = add_cylinder(vertices=12, depth=2.0)
        activate(obj)
        add_deformer('TWIST', twist_factor=1.0)
        settle()
        budget = addon_module("operators.budget")
        saved = budget.MEMORY_BUDGET
        budget.MEMORY_BUDGET = 1000
        try:
            result, message = run_op(bpy.ops.morph.bake_stack, frame_start=1, frame_end=50)
        finally:
            budget.MEMORY_BUDGET = saved
        self.assertEqual(result, {'CANCELLED'})
        self.assertIn(budget.size_text(budget.bake_bytes(24, 50)), message)
        self.assertFalse([kb for kb in obj.data.shape_keys.key_blocks
                          if kb.name.startswith("MorphBake")])

    def test_memory_error_during_bake_rolls_back(self):
        obj = add_cylinder(vertices=12, depth=2.0)
        activate(obj)
        add_deformer('TWIST', twist_factor=1.0)
        settle()
        before = user_state(obj)
        lv = live()
        real = lv.evaluate_object
        count = []

        def failing(*args, **kwargs):
            count.append(1)
            if len(count) == 4:
                raise MemoryError()
            return real(*args, **kwargs)

        lv.evaluate_object = failing
        try:
            with captured_stderr() as cap:
                result, message = run_op(bpy.ops.morph.bake_stack, frame_start=1, frame_end=10)
        finally:
            lv.evaluate_object = real
        self.assertEqual(result, {'CANCELLED'})
        self.assertIn("not enough memory", message)
        self.assertEqual(tracebacks(cap.text), [])
        self.assertFalse(obj.morph.baked)
        self.assertEqual(obj.morph.bake_keys, "")
        self.assertFalse([kb for kb in obj.data.shape_keys.key_blocks
                          if kb.name.startswith("MorphBake")])
        self.assertEqual(user_state(obj), before)

    def test_add_ffd_over_budget_adds_nothing(self):
        obj = add_cylinder(vertices=12, depth=2.0)
        activate(obj)
        budget = addon_module("operators.budget")
        saved = budget.MEMORY_BUDGET
        budget.MEMORY_BUDGET = 100
        objects = len(bpy.data.objects)
        try:
            result, message = run_op(bpy.ops.morph.add_ffd)
        finally:
            budget.MEMORY_BUDGET = saved
        self.assertEqual(result, {'CANCELLED'})
        self.assertIn("Nothing added", message)
        self.assertIn(budget.size_text(budget.ffd_binding_bytes(24, (3, 3, 3))), message)
        self.assertEqual(len(bpy.data.objects), objects)
        self.assertEqual(len(obj.morph.deformers), 0)

    def test_memory_error_in_ffd_binding_is_a_message_and_not_retried(self):
        obj = add_cylinder(vertices=12, depth=2.0)
        activate(obj)
        ffd = core("ffd")
        real = ffd.FFD
        calls = []

        def failing(*args, **kwargs):
            calls.append(1)
            raise MemoryError()

        ffd.FFD = failing
        try:
            with captured_stderr() as cap:
                result = bpy.ops.morph.add_ffd()
                d = obj.morph.active
                lat = d.lattice_object
                for frame in range(1, 6):
                    lat.data.points[0].co_deform.x += 0.01
                    bpy.context.scene.frame_set(frame)
        finally:
            ffd.FFD = real
        self.assertEqual(result, {'FINISHED'})
        self.assertIn("not enough memory", d.status)
        self.assertEqual(tracebacks(cap.text), [])
        self.assertEqual(len(calls), 1, "binding is not retried while its inputs stay")
        self.assertTrue(all_keys_finite(obj))


class TestPolylineBoundOnce(MorphTestCase):

    def test_animated_shape_key_does_not_rebind(self):
        obj = add_grid(x=12, y=12, size=2.0)
        activate(obj)
        kb = add_user_key(obj, "Wide", 0.0, scale=1.1)
        kb.keyframe_insert("value", frame=1)
        kb.value = 1.0
        kb.keyframe_insert("value", frame=10)
        polyline = core("polyline")
        real = polyline.bind
        calls = []

        def counting(*args, **kwargs):
            calls.append(1)
            return real(*args, **kwargs)

        bpy.ops.object.mode_set(mode='EDIT')
        bpy.ops.mesh.select_all(action='DESELECT')
        bpy.ops.object.mode_set(mode='OBJECT')
        row = [i for i, v in enumerate(obj.data.vertices) if abs(v.co.y) < 0.1 + 1e-6
               and v.co.y <= 0.0]
        for i in row:
            obj.data.vertices[i].select = True
        polyline.bind = counting
        try:
            bpy.ops.object.mode_set(mode='EDIT')
            result = bpy.ops.morph.add_polyline()
            bpy.ops.object.mode_set(mode='OBJECT')
            if result != {'FINISHED'}:
                self.skipTest(f"add_polyline: {result}")
            settle()
            calls.clear()
            for frame in range(1, 11):
                bpy.context.scene.frame_set(frame)
        finally:
            polyline.bind = real
        self.assertEqual(calls, [], "the rest shape changed every frame: bound once")


class TestSharedMeshes(MorphTestCase):

    def test_two_stacks_on_one_mesh_one_shown_the_other_says_why(self):
        a = add_cylinder(vertices=12, depth=2.0, name="A")
        activate(a)
        add_deformer('TWIST', twist_factor=1.0)
        settle()
        b = a.copy()                    # a linked duplicate (Alt+D): same mesh, same stack
        b.name = "B"
        bpy.context.scene.collection.objects.link(b)
        activate(b)
        d = add_deformer('TAPER')
        settle()
        self.assertIn("'A'", live().status(b))
        self.assertIn("Make Single User", live().status(b))
        self.assertIn("'B'", live().status(a))
        rest = np.array([v.co[:] for v in a.data.vertices])
        twist = core("global_deform").twist(rest, 1.0)
        from tests.blender.support import evaluated_positions
        self.assertClose(evaluated_positions(b), twist)
        self.assertEqual(bpy.ops.morph.make_single_user(), {'FINISHED'})
        settle()
        self.assertNotEqual(a.data, b.data)
        self.assertIsNone(live().status(b) if live().status(b) else None)
        self.assertClose(evaluated_positions(a), twist)
        taper = core("global_deform").taper(twist, axis=2)
        self.assertClose(evaluated_positions(b), taper, atol=1e-4)
        self.assertIsNotNone(d)


class TestMessages(MorphTestCase):

    def test_degenerate_taper_speaks_the_users_words_and_warns_on_add(self):
        obj = add_grid(x=4, y=4, size=2.0)
        activate(obj)
        with captured_output() as cap:
            assert bpy.ops.morph.add_deformer(kind='TAPER') == {'FINISHED'}
        d = obj.morph.active
        self.assertIn("Warning", cap.text)
        self.assertIn("axis Z", d.status)
        self.assertNotIn("taper:", d.status)
        for problem in live().problems(obj):
            self.assertNotIn("Taper: Taper", problem)
            self.assertIn(obj.name, problem)

    def test_status_is_read_only(self):
        obj = add_grid(x=4, y=4, size=2.0)
        activate(obj)
        d = add_deformer('TAPER')
        settle()
        self.assertTrue(d.status)
        with self.assertRaises((AttributeError, TypeError, RuntimeError)):
            d.status = "x"
        self.assertIsInstance(obj.morph.status, str)


class TestStaleMessages(MorphTestCase):

    def test_polyline_message_follows_the_spline_type(self):
        obj = add_grid(x=10, y=4, size=2.0)
        activate(obj)
        self.assertEqual(bpy.ops.morph.add_polyline(source='LINE', points=4), {'FINISHED'})
        d = obj.morph.active
        spline = d.curve_object.data.splines[0]
        settle()
        self.assertEqual(d.status, "")
        spline.type = 'BEZIER'
        settle()
        self.assertIn("Bezier", d.status)
        spline.type = 'NURBS'          # still refused, for another reason: said so
        settle()
        self.assertIn("Nurbs", d.status)
        self.assertNotIn("Bezier", d.status)
        spline.type = 'POLY'           # (the conversions added points: it asks for a Bind)
        settle()
        self.assertNotIn("Nurbs", d.status)
        self.assertNotIn("Poly spline", d.status)


class TestEnableShowsTheCurrentFrame(unittest.TestCase):

    def test_enabling_on_an_open_file_evaluates_at_once(self):
        reset_scene()
        tmp = tempfile.mkdtemp()
        obj = add_cylinder(vertices=12, depth=2.0, name="Twisted")
        activate(obj)
        d = add_deformer('TWIST', twist_factor=0.0)
        obj.keyframe_insert(d.path_from_id("twist_factor"), frame=1)
        d.twist_factor = 2.0
        obj.keyframe_insert(d.path_from_id("twist_factor"), frame=11)
        settle()
        rest = np.array([v.co[:] for v in obj.data.vertices])
        filepath = os.path.join(tmp, "enable.blend")
        bpy.ops.wm.save_as_mainfile(filepath=filepath)
        reset_scene()
        out = os.path.join(tmp, "out.json")
        script = textwrap.dedent(f"""
            import json, os, sys, numpy as np, bpy
            bpy.ops.wm.open_mainfile(filepath={filepath!r})
            bpy.context.scene.frame_set(6)         # Morph is not enabled yet
            bpy.ops.preferences.addon_enable(module={ADDON_MODULE!r})
            obj = bpy.data.objects["Twisted"]
            ev = obj.evaluated_get(bpy.context.evaluated_depsgraph_get()).data
            e = np.empty(len(ev.vertices) * 3, np.float32)
            ev.vertices.foreach_get("co", e)
            json.dump(e.tolist(), open({out!r}, "w"))
            sys.stdout.flush(); sys.stderr.flush(); os._exit(0)
        """)
        proc, _ = run_fresh(script)
        self.assertTrue(os.path.exists(out), proc.stderr[-3000:])
        got = np.array(json.load(open(out))).reshape(-1, 3)
        want = core("global_deform").twist(rest, 1.0)     # frame 6: halfway
        np.testing.assert_allclose(got, want, atol=1e-3)


if __name__ == "__main__":
    unittest.main()
