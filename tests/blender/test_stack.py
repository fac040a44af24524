# SPDX-License-Identifier: GPL-3.0-or-later
"""The deformer stack behaves like modifiers: non-destructive, ordered, toggled, and
its keyframes follow its deformers; bad input gets a message, never a traceback."""

import math
import os
import tempfile
import unittest

import bpy
import numpy as np

from tests.blender.support import (
    MorphTestCase, activate, add_cylinder, add_deformer, add_grid, core, evaluated_positions,
    addon_module, key_snapshot, live, path, reset_scene, rest_positions,
)


def fcurve_paths(obj):
    animpaths = addon_module("operators.animpaths")
    return sorted(fc.data_path for fcs in animpaths.fcurve_collections(obj, drivers=False)
                  for fc in fcs)


class TestNonDestructive(MorphTestCase):

    def test_mesh_and_user_shape_keys_are_never_written(self):
        gd = core("global_deform")
        obj = add_cylinder(vertices=12, depth=2.0)
        obj.shape_key_add(name="Basis", from_mix=False)
        smile = obj.shape_key_add(name="Smile", from_mix=False)
        co = np.empty(len(smile.points) * 3, np.float32)
        smile.points.foreach_get("co", co)
        co = co.reshape(-1, 3)
        co[:, 0] *= 1.5
        smile.points.foreach_set("co", co.ravel())
        smile.value = 0.5
        obj.active_shape_key_index = 1
        d = add_deformer('TWIST', twist_factor=0.0)
        self.assertEqual(obj.active_shape_key.name, "Smile", "the user's key stays active")
        obj.keyframe_insert(path(d, "twist_factor"), frame=1)
        d.twist_factor = 1.0
        obj.keyframe_insert(path(d, "twist_factor"), frame=5)
        before = key_snapshot(obj)
        basis = rest_positions(obj)
        for frame in (1, 3, 5, 2):
            self.scene.frame_set(frame)
            # The stack deforms the user's shape-key mix, like a modifier would.
            mix = basis.copy()
            mix[:, 0] += 0.5 * 0.5 * basis[:, 0]
            self.assertClose(evaluated_positions(obj), gd.twist(mix, d.twist_factor),
                             msg=f"frame {frame}")
        after = key_snapshot(obj)
        for name in ("vertices", "Basis", "Smile"):
            b, a = before[name], after[name]
            if name == "vertices":
                np.testing.assert_array_equal(a, b)
            else:
                np.testing.assert_array_equal(a[0], b[0])
                self.assertEqual(a[1:], b[1:])

    def test_unchanged_stack_is_not_reevaluated(self):
        obj = add_cylinder()
        add_deformer('TWIST', twist_factor=1.0)
        kinds = addon_module("operators.kinds")
        twist = kinds.KINDS['TWIST']
        calls = []
        original = twist.deform
        twist.deform = lambda d, co, ctx: (calls.append(1), original(d, co, ctx))[1]
        try:
            for frame in (2, 3, 4, 5):
                self.scene.frame_set(frame)
            self.assertEqual(calls, [], "nothing is animated: no evaluation is needed")
            obj.morph.deformers[0].twist_factor = 1.5
            self.assertEqual(len(calls), 1)
        finally:
            twist.deform = original

    def test_enable_viewport_and_render_toggles(self):
        gd = core("global_deform")
        obj = add_cylinder()
        rest = rest_positions(obj)
        d = add_deformer('TWIST', twist_factor=1.0)
        twisted = gd.twist(rest, 1.0)
        self.assertClose(evaluated_positions(obj), twisted)
        d.enabled = False
        self.assertClose(evaluated_positions(obj), rest)
        d.enabled = True
        d.show_viewport = False
        self.assertClose(evaluated_positions(obj), rest)
        obj.morph.enabled = False
        self.assertClose(evaluated_positions(obj), rest)
        obj.morph.enabled = True

        # A real render uses "show in render": capture the live key while rendering.
        seen = {}

        def capture(scene, *_):
            kb = obj.data.shape_keys.key_blocks[obj.morph.live_key]
            co = np.empty(len(kb.points) * 3, np.float32)
            kb.points.foreach_get("co", co)
            seen["co"] = co.reshape(-1, 3).astype(np.float64)

        scene = self.scene
        bpy.ops.object.camera_add(location=(0, -8, 0), rotation=(math.pi / 2, 0, 0))
        scene.camera = bpy.context.object
        activate(obj)
        scene.render.engine = 'BLENDER_WORKBENCH'
        scene.render.resolution_x = scene.render.resolution_y = 16
        scene.render.filepath = os.path.join(tempfile.mkdtemp(), "frame")
        bpy.app.handlers.render_pre.append(capture)
        try:
            bpy.ops.render.render(write_still=False)
        finally:
            bpy.app.handlers.render_pre.remove(capture)
        self.assertClose(seen["co"], twisted, msg="render shows the deformer")
        self.assertClose(evaluated_positions(obj), rest, msg="viewport is back after render")
        d.show_render = False
        d.show_viewport = True
        bpy.app.handlers.render_pre.append(capture)
        try:
            bpy.ops.render.render(write_still=False)
        finally:
            bpy.app.handlers.render_pre.remove(capture)
        self.assertClose(seen["co"], rest, msg="render hides the deformer")
        self.assertClose(evaluated_positions(obj), twisted)

    def test_removing_the_last_deformer_restores_the_mesh(self):
        obj = add_cylinder()
        self.assertIsNone(obj.data.shape_keys)
        add_deformer('TAPER')
        self.assertIsNotNone(obj.data.shape_keys)
        self.assertEqual(obj.active_shape_key.name, "Basis", "Edit Mode edits the Basis")
        self.assertEqual(bpy.ops.morph.remove_deformer(), {'FINISHED'})
        self.assertIsNone(obj.data.shape_keys, "the Basis Morph added is gone again")
        self.assertClose(evaluated_positions(obj), rest_positions(obj))


class TestStackEditing(MorphTestCase):

    def test_keyframes_follow_move_remove_and_duplicate(self):
        gd = core("global_deform")
        obj = add_cylinder()
        rest = rest_positions(obj)
        twist = add_deformer('TWIST', twist_factor=0.0)
        obj.keyframe_insert(path(twist, "twist_factor"), frame=1)
        twist.twist_factor = 2.0
        obj.keyframe_insert(path(twist, "twist_factor"), frame=9)
        taper = add_deformer('TAPER', end_scale=0.5)
        obj.keyframe_insert(path(taper, "end_scale"), frame=1)
        self.assertEqual(fcurve_paths(obj), ["morph.deformers[0].twist_factor",
                                             "morph.deformers[1].end_scale"])
        bpy.ops.morph.move_deformer(direction='UP')   # taper first now
        self.assertEqual([d.name for d in obj.morph.deformers], ["Taper", "Twist"])
        self.assertEqual(fcurve_paths(obj), ["morph.deformers[0].end_scale",
                                             "morph.deformers[1].twist_factor"])
        self.scene.frame_set(5)
        twist = obj.morph.deformers[1]
        self.assertAlmostEqual(twist.twist_factor, 1.0, places=4)  # still animated
        self.assertClose(evaluated_positions(obj),
                         gd.twist(gd.taper(rest, end_scale=0.5), twist.twist_factor))
        obj.morph.active_index = 0
        self.assertEqual(bpy.ops.morph.duplicate_deformer(), {'FINISHED'})
        self.assertEqual([d.name for d in obj.morph.deformers], ["Taper", "Taper.001", "Twist"])
        self.assertEqual(obj.morph.deformers[1].end_scale, 0.5)
        self.assertNotEqual(obj.morph.deformers[1].uid, obj.morph.deformers[0].uid)
        self.assertEqual(fcurve_paths(obj), ["morph.deformers[0].end_scale",
                                             "morph.deformers[2].twist_factor"])
        obj.morph.active_index = 0
        self.assertEqual(bpy.ops.morph.remove_deformer(), {'FINISHED'})
        self.assertEqual(fcurve_paths(obj), ["morph.deformers[1].twist_factor"])
        self.scene.frame_set(9)
        self.assertAlmostEqual(obj.morph.deformers[1].twist_factor, 2.0, places=4)

    def test_add_menu_lists_every_kind(self):
        kinds = addon_module("operators.kinds")
        self.assertEqual(set(kinds.KINDS), {'TAPER', 'TWIST', 'BEND', 'MATRIX_FIELD', 'WARP', 'FFD',
                                            'GRID2D', 'POLYLINE', 'BLEND_SPACE'})
        add_cylinder()
        for kind in kinds.KINDS:
            self.assertEqual(bpy.ops.morph.add_deformer(kind=kind), {'FINISHED'})
        self.assertEqual(len(bpy.context.object.morph.deformers), len(kinds.KINDS))


class TestBadInput(MorphTestCase):

    def test_non_mesh_object_poll_explains(self):
        bpy.ops.object.camera_add()
        self.assertFalse(bpy.ops.morph.add_deformer.poll())
        with self.assertRaises(RuntimeError) as caught:
            bpy.ops.morph.add_deformer(kind='TWIST')
        self.assertIn("mesh objects", str(caught.exception))

    def test_empty_mesh(self):
        mesh = bpy.data.meshes.new("Empty")
        obj = bpy.data.objects.new("Empty", mesh)
        self.scene.collection.objects.link(obj)
        activate(obj)
        add_deformer('TWIST')
        self.scene.frame_set(3)
        self.assertIn("no vertices", live().status(obj))

    def test_degenerate_taper_and_nan_parameters_keep_rest_shape(self):
        obj = add_grid()       # flat: all z equal
        rest = rest_positions(obj)
        d = add_deformer('TAPER')
        self.assertIn("degenerate", live().status(obj, d))
        self.assertClose(evaluated_positions(obj), rest)
        d.axis = 'X'
        self.assertIsNone(live().status(obj, d))
        d.start_scale = float("nan")
        self.assertIsNotNone(live().status(obj, d))
        self.assertTrue(np.all(np.isfinite(evaluated_positions(obj))))
        self.assertClose(evaluated_positions(obj), rest)

    def test_bend_direction_equal_to_axis(self):
        add_cylinder()
        obj = bpy.context.object
        d = add_deformer('BEND', axis='X', bend_direction='X')
        self.assertIn("Direction must differ", live().status(obj, d))

    def test_hostile_matrix_expressions_are_refused(self):
        obj = add_cylinder()
        rest = rest_positions(obj)
        d = add_deformer('MATRIX_FIELD')
        marker = os.path.join(tempfile.mkdtemp(), "pwned")
        for source in (f"__import__('os').system('touch {marker}')",
                       "x.__class__", "(lambda: 1)()", "open('x')", "[1][0]",
                       "9**9**9**9", "(" * 500 + "1" + ")" * 500):
            d.m00 = source
            message = live().status(obj, d)
            if source.startswith("9**"):
                # Evaluates to inf in float arithmetic (no hang): refused as non-finite.
                self.assertIsNotNone(message, source)
            else:
                self.assertIsNotNone(message, source)
                self.assertIn("m00", message, source)
            self.assertClose(evaluated_positions(obj), rest, msg=source)
        self.assertFalse(os.path.exists(marker))
        d.m00 = "1 + 0.5*sin(z)"
        self.assertIsNone(live().status(obj, d))

    def test_edit_mode_during_playback(self):
        obj = add_cylinder()
        d = add_deformer('TWIST', twist_factor=0.0)
        obj.keyframe_insert(path(d, "twist_factor"), frame=1)
        d.twist_factor = 1.0
        obj.keyframe_insert(path(d, "twist_factor"), frame=5)
        bpy.ops.object.mode_set(mode='EDIT')
        for frame in range(1, 6):
            self.scene.frame_set(frame)
        self.assertIn("Edit Mode", live().status(obj))
        bpy.ops.object.mode_set(mode='OBJECT')
        self.scene.frame_set(5)
        self.assertIsNone(live().status(obj))
        self.assertNotClose(evaluated_positions(obj), rest_positions(obj))

    def test_linked_object_is_read_only(self):
        obj = add_cylinder(name="LinkMe")
        add_deformer('TWIST', twist_factor=1.0)
        path_ = os.path.join(tempfile.mkdtemp(), "library.blend")
        bpy.ops.wm.save_as_mainfile(filepath=path_, copy=True)
        self.scene = reset_scene()
        with bpy.data.libraries.load(path_, link=True) as (src, dst):
            dst.objects = ["LinkMe"]
        linked = dst.objects[0]
        self.scene.collection.objects.link(linked)
        activate(linked)
        self.scene.frame_set(2)
        self.assertIn("read-only", live().status(linked))
        self.assertFalse(bpy.ops.morph.add_deformer.poll())
        with self.assertRaises(RuntimeError) as caught:
            bpy.ops.morph.add_deformer(kind='TAPER')
        self.assertIn("linked", str(caught.exception))


if __name__ == "__main__":
    unittest.main()
