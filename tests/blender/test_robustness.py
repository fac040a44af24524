# SPDX-License-Identifier: GPL-3.0-or-later
"""What users do to Morph's data by hand, and how the stack survives it: the live key
deleted, renamed, cleared or made the Basis; vertex groups edited, renamed, painted;
frame objects deleted; unsupported setups refused with a message; keyframes in the NLA;
bake and apply refusing to run on a failing stack."""

import os
import tempfile
import unittest

import bpy
import numpy as np

from tests.blender.support import (
    MorphTestCase, activate, add_cylinder, add_deformer, add_grid, addon_module, core,
    evaluated_positions, live, path, reset_scene, rest_positions, select_only, settle,
)


def keys_of(obj):
    return [kb.name for kb in obj.data.shape_keys.key_blocks] if obj.data.shape_keys else []


class TestLiveKeyByHand(MorphTestCase):

    def setUp(self):
        super().setUp()
        self.gd = core("global_deform")
        self.obj = add_cylinder(vertices=12, depth=2.0)
        self.rest = rest_positions(self.obj)
        self.d = add_deformer('TWIST', twist_factor=1.0)
        self.twisted = self.gd.twist(self.rest, 1.0)
        self.assertClose(evaluated_positions(self.obj), self.twisted)

    def test_deleted_live_key_comes_back(self):
        obj = self.obj
        obj.shape_key_remove(obj.data.shape_keys.key_blocks["Morph"])
        settle()
        self.assertEqual(keys_of(obj), ["Basis", "Morph"])
        self.assertClose(evaluated_positions(obj), self.twisted)

    def test_renamed_live_key_is_followed(self):
        obj = self.obj
        obj.data.shape_keys.key_blocks["Morph"].name = "Mine now"
        self.d.twist_factor = 0.5
        settle()
        self.assertEqual(keys_of(obj), ["Basis", "Mine now"])
        self.assertEqual(obj.morph.live_key, "Mine now")
        self.assertClose(evaluated_positions(obj), self.gd.twist(self.rest, 0.5))

    def test_cleared_values_mute_and_relative_are_restored(self):
        obj = self.obj
        obj.active_shape_key_index = 1
        bpy.ops.object.shape_key_clear()      # Clear Shape Keys: every value to 0
        settle()
        self.assertClose(evaluated_positions(obj), self.twisted)
        kb = obj.data.shape_keys.key_blocks["Morph"]
        kb.mute = True
        kb.vertex_group = ""
        settle()
        self.assertFalse(kb.mute)
        self.assertClose(evaluated_positions(obj), self.twisted)

    def test_deleted_basis_restores_rest_instead_of_compounding(self):
        obj = self.obj
        obj.shape_key_remove(obj.data.shape_keys.key_blocks["Basis"])
        settle()
        self.assertIn("reference key", live().status(obj))
        self.assertClose(rest_positions(obj), self.rest, msg="rest shape restored")
        for k in (0.3, 0.6, 0.9):
            self.d.twist_factor = k
            settle()
            self.assertClose(evaluated_positions(obj), self.gd.twist(self.rest, k), msg=str(k))
        names = keys_of(obj)
        self.assertEqual(names[0], "Basis")
        self.assertEqual(obj.data.shape_keys.reference_key.name, "Basis")
        self.assertNotEqual(obj.morph.live_key, "Basis")

    def test_absolute_shape_keys_are_refused(self):
        obj = self.obj
        obj.data.shape_keys.use_relative = False
        self.d.twist_factor = 0.2
        settle()
        self.assertIn("Absolute shape keys", live().status(obj))


class TestVertexGroupsByHand(MorphTestCase):

    def setUp(self):
        super().setUp()
        self.gd = core("global_deform")
        self.obj = add_cylinder(vertices=12, depth=2.0)
        self.rest = rest_positions(self.obj)
        self.upper = [i for i, c in enumerate(self.rest) if c[2] > 0]
        self.group = self.obj.vertex_groups.new(name="upper")
        self.group.add(self.upper, 1.0, 'REPLACE')
        self.d = add_deformer('TWIST', twist_factor=1.0, vertex_group="upper")
        self.full = self.gd.twist(self.rest, 1.0)

    def expected(self, weights):
        return self.rest + weights[:, None] * (self.full - self.rest)

    def weights(self, indices):
        w = np.zeros(len(self.rest))
        w[indices] = 1.0
        return w

    def test_invert_operator_updates_the_mask(self):
        self.assertClose(evaluated_positions(self.obj), self.expected(self.weights(self.upper)))
        bpy.ops.object.vertex_group_invert()
        settle()
        lower = [i for i in range(len(self.rest)) if i not in self.upper]
        self.assertClose(evaluated_positions(self.obj), self.expected(self.weights(lower)))

    def test_renamed_group_is_followed(self):
        self.group.name = "top"
        settle()
        self.assertEqual(self.d.vertex_group, "top")
        self.assertIsNone(live().status(self.obj, self.d))
        self.assertClose(evaluated_positions(self.obj), self.expected(self.weights(self.upper)))

    def test_deleted_group_is_reported(self):
        self.obj.vertex_groups.remove(self.group)
        settle()
        self.assertIn("not found", live().status(self.obj, self.d))

    def test_weight_paint_round_trip_and_refresh(self):
        bpy.ops.object.mode_set(mode='WEIGHT_PAINT')
        self.group.add(list(range(len(self.rest))), 0.5, 'REPLACE')
        bpy.ops.object.mode_set(mode='OBJECT')
        settle()
        self.assertClose(evaluated_positions(self.obj), self.expected(np.full(len(self.rest), 0.5)))
        # A script changing weights without any update: Refresh re-reads them.
        self.group.add(list(range(len(self.rest))), 0.25, 'REPLACE')
        self.assertEqual(bpy.ops.morph.refresh_stack(), {'FINISHED'})
        self.assertClose(evaluated_positions(self.obj), self.expected(np.full(len(self.rest), 0.25)))


class TestFrameAndSetups(MorphTestCase):

    def test_deleted_frame_object_is_reported(self):
        obj = add_cylinder()
        bpy.ops.object.empty_add(location=(0, 0, 1))
        empty = bpy.context.object
        activate(obj)
        d = add_deformer('TWIST', twist_factor=1.0)
        d.frame_object = empty
        activate(empty)
        bpy.ops.object.delete()
        settle()
        message = live().status(obj, d)
        self.assertIsNotNone(message)
        self.assertIn("frame object", message)

    def test_library_override_is_read_only(self):
        obj = add_cylinder(name="Over")
        add_deformer('TWIST', twist_factor=1.0)
        filepath = os.path.join(tempfile.mkdtemp(), "lib.blend")
        bpy.ops.wm.save_as_mainfile(filepath=filepath, copy=True)
        reset_scene()
        with bpy.data.libraries.load(filepath, link=True) as (_src, dst):
            dst.objects = ["Over"]
        linked = dst.objects[0]
        bpy.context.scene.collection.objects.link(linked)
        override = linked.override_create(remap_local_usages=True)
        settle()
        message = live().status(override)
        self.assertIsNotNone(message)
        self.assertIn("override", message.lower())
        activate(override)
        self.assertFalse(bpy.ops.morph.add_deformer.poll())

    def test_warp_added_in_edit_mode_without_selection_warns(self):
        obj = add_grid()
        select_only(obj, [])
        bpy.ops.object.mode_set(mode='EDIT')
        self.assertEqual(bpy.ops.morph.add_deformer(kind='WARP'), {'FINISHED'})
        bpy.ops.object.mode_set(mode='OBJECT')
        self.assertEqual(obj.morph.deformers[0].seed_group, "")
        self.assertIn("no seed", live().status(obj, obj.morph.deformers[0]))

    def test_keyframes_in_nla_strips_follow_moves(self):
        obj = add_cylinder()
        twist = add_deformer('TWIST', twist_factor=0.0)
        obj.keyframe_insert(path(twist, "twist_factor"), frame=1)
        twist.twist_factor = 2.0
        obj.keyframe_insert(path(twist, "twist_factor"), frame=9)
        add_deformer('TAPER', end_scale=0.5)
        anim = obj.animation_data
        track = anim.nla_tracks.new()
        track.strips.new("pushed", 1, anim.action)
        anim.action = None
        self.scene.frame_set(9)
        self.assertAlmostEqual(obj.morph.deformers[0].twist_factor, 2.0, places=4)
        obj.morph.active_index = 1
        self.assertEqual(bpy.ops.morph.move_deformer(direction='UP'), {'FINISHED'})
        self.scene.frame_set(1)
        self.scene.frame_set(9)
        self.assertEqual(obj.morph.deformers[1].kind, 'TWIST')
        self.assertAlmostEqual(obj.morph.deformers[1].twist_factor, 2.0, places=4)


class TestBakeApplyRefuseFailures(MorphTestCase):

    def test_apply_refuses_a_failing_stack_and_keeps_everything(self):
        obj = add_grid()   # flat: taper along Z has no extent
        rest = rest_positions(obj)
        add_deformer('TAPER')
        with self.assertRaises(RuntimeError) as caught:
            bpy.ops.morph.apply_stack()
        self.assertIn("degenerate", str(caught.exception))
        self.assertEqual(len(obj.morph.deformers), 1)
        self.assertClose(rest_positions(obj), rest)

    def test_bake_refuses_a_failing_stack(self):
        obj = add_grid()
        add_deformer('TAPER')
        before = keys_of(obj)
        with self.assertRaises(RuntimeError) as caught:
            bpy.ops.morph.bake_stack(frame_start=1, frame_end=3)
        self.assertIn("degenerate", str(caught.exception))
        self.assertFalse(obj.morph.baked)
        self.assertEqual(keys_of(obj), before)

    def test_apply_with_real_user_shape_key_offsets(self):
        gd = core("global_deform")
        obj = add_cylinder()
        obj.shape_key_add(name="Basis", from_mix=False)
        wide = obj.shape_key_add(name="Wide", from_mix=False)
        co = np.empty(len(wide.points) * 3, np.float32)
        wide.points.foreach_get("co", co)
        co = co.reshape(-1, 3)
        co[:, 0] *= 2.0
        wide.points.foreach_set("co", co.ravel())
        wide.value = 0.0
        basis = rest_positions(obj)
        add_deformer('TWIST', twist_factor=0.7)
        result = evaluated_positions(obj)
        self.assertClose(result, gd.twist(basis, 0.7))
        self.assertEqual(bpy.ops.morph.apply_stack(), {'FINISHED'})
        self.assertEqual(keys_of(obj), ["Basis", "Wide"])
        self.assertClose(evaluated_positions(obj), result)
        # The user's key keeps its offset from the (new) Basis.
        obj.data.shape_keys.key_blocks["Wide"].value = 1.0
        offset = co.astype(np.float64) - basis
        self.assertClose(evaluated_positions(obj), result + offset)

    def test_bake_escape_removes_what_was_baked_and_rebake_needs_free(self):
        import types
        obj = add_cylinder()
        d = add_deformer('TWIST', twist_factor=0.0)
        obj.keyframe_insert(path(d, "twist_factor"), frame=1)
        d.twist_factor = 1.0
        obj.keyframe_insert(path(d, "twist_factor"), frame=10)
        self.scene.frame_set(3)
        keys_before = keys_of(obj)
        cls = bpy.types.MORPH_OT_bake_stack
        op = types.SimpleNamespace(frame_start=1, frame_end=10, frame_step=1,
                                   report=lambda *a: None)
        for name in ("_start", "_step", "_abort", "_finish"):
            setattr(op, name, types.MethodType(getattr(cls, name), op))
        for name in ("step_errors", "failure_prefix", "cancel_message", "steps_per_tick"):
            setattr(op, name, getattr(cls, name))
        op._end_modal = lambda context: None
        self.assertTrue(op._start(bpy.context))
        for _ in range(4):
            op._step(bpy.context)
        self.assertEqual(len(keys_of(obj)), len(keys_before) + 4)
        event = types.SimpleNamespace(type='ESC', value='PRESS')
        self.assertEqual(cls.modal(op, bpy.context, event), {'CANCELLED'})
        self.assertEqual(keys_of(obj), keys_before)
        self.assertEqual(self.scene.frame_current, 3)
        self.assertFalse(obj.morph.baked)
        self.assertEqual(bpy.ops.morph.bake_stack(frame_start=1, frame_end=3), {'FINISHED'})
        self.assertFalse(bpy.ops.morph.bake_stack.poll(), "a second bake needs Free Bake first")

    def test_baked_keys_are_constant_between_frames(self):
        obj = add_cylinder()
        d = add_deformer('TWIST', twist_factor=0.0)
        obj.keyframe_insert(path(d, "twist_factor"), frame=1)
        d.twist_factor = 1.0
        obj.keyframe_insert(path(d, "twist_factor"), frame=4)
        live_at = {}
        for f in (1, 2, 3, 4):
            self.scene.frame_set(f)
            live_at[f] = evaluated_positions(obj)
        self.assertEqual(bpy.ops.morph.bake_stack(frame_start=1, frame_end=4), {'FINISHED'})
        animpaths = addon_module("operators.animpaths")
        keys = obj.data.shape_keys
        for f in (1, 2, 3, 4):
            fc = animpaths.find_fcurve(keys, f'key_blocks["MorphBake.{f:04d}"].value')
            self.assertIsNotNone(fc)
            self.assertEqual({k.interpolation for k in fc.keyframe_points}, {'CONSTANT'})
        self.scene.frame_set(2, subframe=0.5)
        self.assertClose(evaluated_positions(obj), live_at[2], msg="subframe 2.5 holds frame 2")


if __name__ == "__main__":
    unittest.main()
