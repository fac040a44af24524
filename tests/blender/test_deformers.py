# SPDX-License-Identifier: GPL-3.0-or-later
"""Each deformer kind, added through the operators, keyframed, stepped through frames,
and compared with the numpy core on the same rest mesh."""

import math
import types
import unittest

import bmesh
import bpy
import numpy as np

from tests.blender.support import (
    MorphTestCase, activate, add_cylinder, add_deformer, add_grid, add_seeded_warp, core,
    evaluated_positions, path, reset_scene, rest_positions, select_only,
)
from tests.blender.support import live as live_module


class TestGlobalDeformers(MorphTestCase):

    def test_twist_keyframed_matches_core(self):
        gd = core("global_deform")
        obj = add_cylinder(vertices=16, depth=2.0)
        rest = rest_positions(obj)
        d = add_deformer('TWIST', twist_factor=0.0)
        obj.keyframe_insert(path(d, "twist_factor"), frame=1)
        d.twist_factor = 2.0
        obj.keyframe_insert(path(d, "twist_factor"), frame=11)
        seen = set()
        for frame in (1, 4, 11):
            self.scene.frame_set(frame)
            k = d.twist_factor
            seen.add(round(k, 6))
            self.assertClose(evaluated_positions(obj), gd.twist(rest, k, axis=2), msg=f"frame {frame}")
        self.assertEqual(len(seen), 3, "the keyframed factor must change between frames")
        self.scene.frame_set(11)
        self.assertNotClose(evaluated_positions(obj), rest)

    def test_twist_factor_driven(self):
        gd = core("global_deform")
        obj = add_cylinder(vertices=16, depth=2.0)
        rest = rest_positions(obj)
        d = add_deformer('TWIST')
        fcurve = obj.driver_add(path(d, "twist_factor"))
        fcurve.driver.type = 'SCRIPTED'
        fcurve.driver.expression = "frame * 0.1"
        for frame in (2, 9):
            self.scene.frame_set(frame)
            self.assertAlmostEqual(d.twist_factor, frame * 0.1, places=5)
            self.assertClose(evaluated_positions(obj), gd.twist(rest, frame * 0.1))

    def test_twist_seed_formula_by_hand(self):
        # x' = x cos(kz) - y sin(kz), y' = x sin(kz) + y cos(kz): a vertex at (1, 0, 1)
        # with k = pi/2 lands at (0, 1, 1).
        obj = add_cylinder(vertices=4, depth=2.0)
        add_deformer('TWIST', twist_factor=math.pi / 2)
        rest = rest_positions(obj)
        got = evaluated_positions(obj)
        i = int(np.argmin(np.linalg.norm(rest - (1.0, 0.0, 1.0), axis=1)))
        self.assertClose(rest[i], (1.0, 0.0, 1.0), atol=1e-6)
        self.assertClose(got[i], (0.0, 1.0, 1.0), atol=1e-5)

    def test_taper_seed_formula(self):
        # s(z) = (max z - z) / (max z - min z): the top shrinks to the axis, the bottom stays.
        obj = add_cylinder(vertices=8, depth=2.0)
        add_deformer('TAPER')
        rest = rest_positions(obj)
        got = evaluated_positions(obj)
        s = (rest[:, 2].max() - rest[:, 2]) / (rest[:, 2].max() - rest[:, 2].min())
        expected = rest.copy()
        expected[:, 0] *= s
        expected[:, 1] *= s
        self.assertClose(got, expected)
        top = rest[:, 2] > 0.5
        self.assertClose(got[top][:, :2], np.zeros((top.sum(), 2)), atol=1e-6)

    def test_taper_scales_and_axis(self):
        gd = core("global_deform")
        obj = add_cylinder(vertices=8, depth=2.0)
        obj.rotation_euler = (0.0, 0.0, 0.0)
        d = add_deformer('TAPER', axis='X', start_scale=0.5, end_scale=2.0)
        obj.keyframe_insert(path(d, "end_scale"), frame=1)
        d.end_scale = 3.0
        obj.keyframe_insert(path(d, "end_scale"), frame=5)
        rest = rest_positions(obj)
        for frame in (1, 3, 5):
            self.scene.frame_set(frame)
            self.assertClose(evaluated_positions(obj),
                             gd.taper(rest, axis=0, start_scale=0.5, end_scale=d.end_scale))

    def test_bend_matches_core(self):
        gd = core("global_deform")
        obj = add_cylinder(vertices=12, depth=4.0)
        obj.scale = (0.2, 0.2, 1.0)
        bpy.ops.object.transform_apply(location=False, rotation=False, scale=True)
        d = add_deformer('BEND', bend_rate=0.0, bend_center=-2.0)
        obj.keyframe_insert(path(d, "bend_rate"), frame=1)
        d.bend_rate = math.pi / 4
        obj.keyframe_insert(path(d, "bend_rate"), frame=9)
        rest = rest_positions(obj)
        for frame in (1, 5, 9):
            self.scene.frame_set(frame)
            self.assertClose(evaluated_positions(obj),
                             gd.bend(rest, d.bend_rate, center=-2.0, axis=2, direction=0))
        self.assertNotClose(evaluated_positions(obj), rest)

    def test_frame_object_defines_space(self):
        gd = core("global_deform")
        obj = add_cylinder(vertices=12, depth=2.0)
        bpy.ops.object.empty_add(location=(0.3, -0.2, 0.5), rotation=(0.4, 0.0, 0.7))
        frame = bpy.context.active_object
        activate(obj)
        d = add_deformer('TWIST', twist_factor=1.2)
        d.frame_object = frame
        rest = rest_positions(obj)

        def expected():
            m = np.array(frame.matrix_world.inverted() @ obj.matrix_world)
            local_to_frame = rest @ m[:3, :3].T + m[:3, 3]
            out = gd.twist(local_to_frame, 1.2)
            return (out - m[:3, 3]) @ np.linalg.inv(m[:3, :3]).T

        self.assertClose(evaluated_positions(obj), expected())
        # Moving the frame object re-evaluates (depsgraph update), keyframed or not.
        frame.keyframe_insert("location", frame=1)
        frame.location = (1.0, 1.0, -0.5)
        frame.keyframe_insert("location", frame=10)
        for f in (4, 10):
            self.scene.frame_set(f)
            self.assertClose(evaluated_positions(obj), expected(), msg=f"frame {f}")

    def test_strength_and_vertex_group_mask(self):
        gd = core("global_deform")
        obj = add_cylinder(vertices=12, depth=2.0)
        rest = rest_positions(obj)
        group = obj.vertex_groups.new(name="upper")
        upper = [i for i, c in enumerate(rest) if c[2] > 0]
        group.add(upper, 0.5, 'REPLACE')
        d = add_deformer('TWIST', twist_factor=1.0, vertex_group="upper", strength=0.8)
        full = gd.twist(rest, 1.0)
        w = np.zeros(len(rest))
        w[upper] = 0.5
        self.assertClose(evaluated_positions(obj), rest + (0.8 * w)[:, None] * (full - rest))
        d.invert_vertex_group = True
        self.assertClose(evaluated_positions(obj), rest + (0.8 * (1 - w))[:, None] * (full - rest))
        obj.keyframe_insert(path(d, "strength"), frame=1)
        d.strength = 0.0
        obj.keyframe_insert(path(d, "strength"), frame=3)
        self.scene.frame_set(3)
        self.assertClose(evaluated_positions(obj), rest)

    def test_matrix_field_expressions_time_and_parameters(self):
        obj = add_cylinder(vertices=8, depth=2.0)
        d = add_deformer('MATRIX_FIELD')
        # A scale by (1 + a z) in x and y, and a time-dependent shear of x by z.
        d.m00 = "1 + a*z"
        d.m11 = "1 + a*z"
        d.m02 = "sin(t)"
        d.param_a = 0.0
        obj.keyframe_insert(path(d, "param_a"), frame=1)
        d.param_a = 0.5
        obj.keyframe_insert(path(d, "param_a"), frame=25)
        rest = rest_positions(obj)
        fps = self.scene.render.fps / self.scene.render.fps_base
        for frame in (1, 13, 25):
            self.scene.frame_set(frame)
            a, t = d.param_a, frame / fps
            x, y, z = rest.T
            expected = np.stack([(1 + a * z) * x + math.sin(t) * z, (1 + a * z) * y, z], axis=1)
            self.assertClose(evaluated_positions(obj), expected, msg=f"frame {frame}")

    def test_stack_order_matters_and_follows_moves(self):
        gd = core("global_deform")
        obj = add_cylinder(vertices=12, depth=2.0)
        rest = rest_positions(obj)
        add_deformer('TWIST', twist_factor=1.0)
        add_deformer('TAPER', axis='X', start_scale=1.0, end_scale=0.3)
        twist_then_taper = gd.taper(gd.twist(rest, 1.0), axis=0, start_scale=1.0, end_scale=0.3)
        self.assertClose(evaluated_positions(obj), twist_then_taper)
        self.assertEqual(bpy.ops.morph.move_deformer(direction='UP'), {'FINISHED'})
        self.assertEqual([d.kind for d in obj.morph.deformers], ['TAPER', 'TWIST'])
        taper_then_twist = gd.twist(gd.taper(rest, axis=0, start_scale=1.0, end_scale=0.3), 1.0)
        self.assertClose(evaluated_positions(obj), taper_then_twist)
        self.assertNotClose(twist_then_taper, taper_then_twist)


class TestWarp(MorphTestCase):

    def _warp_on_grid(self):
        obj = add_grid(x=9, y=9, size=2.0)
        rest = rest_positions(obj)
        centre = int(np.argmin(np.linalg.norm(rest, axis=1)))
        d = add_seeded_warp(obj, [centre])
        return obj, d, rest, centre

    def test_warp_keyframed_displacement_matches_core(self):
        warp = core("warp")
        obj, d, rest, centre = self._warp_on_grid()
        self.assertEqual(d.seed_group, f"Morph Seeds {d.name}")
        self.assertEqual(d.bound_vertex_count, len(rest))
        edges = np.array([e.vertices[:] for e in obj.data.edges])
        d.reach, d.shape = 3, -1
        d.displacement = (0.0, 0.0, 0.0)
        obj.keyframe_insert(path(d, "displacement"), frame=1)
        d.displacement = (0.0, 0.0, 1.0)
        obj.keyframe_insert(path(d, "displacement"), frame=9)
        for frame in (1, 5, 9):
            self.scene.frame_set(frame)
            D = np.array(d.displacement)
            expected = warp.pull(rest, edges, [centre], D, 3, -1)
            got = evaluated_positions(obj)
            self.assertClose(got, expected, msg=f"frame {frame}")
        got = evaluated_positions(obj)
        self.assertClose(got[centre], rest[centre] + (0, 0, 1))
        hops = warp.hop_distance(edges, len(rest), [centre])
        self.assertClose(got[hops > 3], rest[hops > 3])
        # S(1) = (1 - 1/4)^2 for n = 3, k = -1, by hand.
        ring1 = np.flatnonzero(hops == 1)
        self.assertClose(got[ring1, 2] - rest[ring1, 2], np.full(len(ring1), 0.75 ** 2))

    def test_warp_reach_and_shape_keyframable(self):
        warp = core("warp")
        obj, d, rest, centre = self._warp_on_grid()
        edges = np.array([e.vertices[:] for e in obj.data.edges])
        d.displacement = (0.0, 0.0, 1.0)
        d.reach = 1
        obj.keyframe_insert(path(d, "reach"), frame=1)
        d.reach = 4
        obj.keyframe_insert(path(d, "reach"), frame=5)
        for k in (-2, 0, 2):
            d.shape = k
            for frame in (1, 5):
                self.scene.frame_set(frame)
                self.assertClose(evaluated_positions(obj),
                                 warp.pull(rest, edges, [centre], (0, 0, 1), d.reach, k))

    def test_needs_rebind_after_topology_change(self):
        obj, d, rest, centre = self._warp_on_grid()
        d.displacement = (0.0, 0.0, 1.0)
        live = live_module()
        self.assertNotClose(evaluated_positions(obj), rest)
        before = {kb.name for kb in obj.data.shape_keys.key_blocks}
        bpy.ops.object.mode_set(mode='EDIT')
        bpy.ops.mesh.select_all(action='SELECT')
        bpy.ops.mesh.subdivide()
        bpy.ops.object.mode_set(mode='OBJECT')
        self.scene.frame_set(2)
        n = len(obj.data.vertices)
        self.assertGreater(n, len(rest))
        self.assertIn("Needs rebind", live.status(obj, d))
        self.assertClose(evaluated_positions(obj), rest_positions(obj))
        self.assertEqual({kb.name for kb in obj.data.shape_keys.key_blocks}, before)
        activate(obj)
        self.assertEqual(bpy.ops.morph.bind_deformer(), {'FINISHED'})
        self.assertIsNone(live.status(obj, d))
        self.assertEqual(d.bound_vertex_count, n)
        self.assertNotClose(evaluated_positions(obj), rest_positions(obj))

    def test_pull_tool_in_edit_mode(self):
        warp = core("warp")
        obj = add_grid(x=7, y=7, size=2.0)
        rest = rest_positions(obj)
        edges = np.array([e.vertices[:] for e in obj.data.edges])
        centre = int(np.argmin(np.linalg.norm(rest, axis=1)))
        select_only(obj, [centre])
        bpy.ops.object.mode_set(mode='EDIT')
        result = bpy.ops.morph.pull_seeds(displacement=(0, 0, 0.5), reach=2, shape=1)
        self.assertEqual(result, {'FINISHED'})
        bpy.ops.object.mode_set(mode='OBJECT')
        self.assertClose(rest_positions(obj), warp.pull(rest, edges, [centre], (0, 0, 0.5), 2, 1))
        # Nothing selected: a clear error, nothing changes.
        select_only(obj, [])
        before = rest_positions(obj)
        bpy.ops.object.mode_set(mode='EDIT')
        with self.assertRaises(RuntimeError) as caught:
            bpy.ops.morph.pull_seeds(displacement=(0, 0, 1))
        self.assertIn("Select the vertices", str(caught.exception))
        bpy.ops.object.mode_set(mode='OBJECT')
        self.assertClose(rest_positions(obj), before)


class _Event:
    def __init__(self, type, value='PRESS', ctrl=False):
        self.type, self.value, self.ctrl = type, value, ctrl


class _Area:
    def __init__(self):
        self.header = "unset"

    def header_text_set(self, text):
        self.header = text


class _ModalContext:
    def __init__(self):
        self.area = _Area()


class TestPullToolModal(MorphTestCase):
    """The modal pull tool's keys, driven with stand-in events on a real edit mesh
    (mouse dragging needs a real 3D view and is exercised by hand)."""

    def _start(self):
        obj = add_grid(x=7, y=7, size=2.0)
        self.rest = rest_positions(obj)
        self.edges = np.array([e.vertices[:] for e in obj.data.edges])
        self.centre = int(np.argmin(np.linalg.norm(self.rest, axis=1)))
        select_only(obj, [self.centre])
        bpy.ops.object.mode_set(mode='EDIT')
        cls = bpy.types.MORPH_OT_pull_seeds
        op = types.SimpleNamespace(displacement=(0.0, 0.0, 0.4), reach=2, shape=0,
                                   metric='HOPS', report=lambda *a: None)
        for name in ("_prepare", "_apply", "_write", "_header", "_finish"):
            setattr(op, name, types.MethodType(getattr(cls, name), op))
        ctx = types.SimpleNamespace(object=obj)
        self.assertTrue(op._prepare(ctx))
        self.obj, self.op, self.cls = obj, op, cls
        return _ModalContext()

    def _edit_positions(self):
        bm = bmesh.from_edit_mesh(self.obj.data)
        return np.array([v.co[:] for v in bm.verts])

    def test_wheel_sets_reach_ctrl_wheel_sets_shape_enter_confirms(self):
        warp = core("warp")
        ctx = self._start()
        modal = self.cls.modal
        self.assertEqual(modal(self.op, ctx, _Event('WHEELUPMOUSE')), {'RUNNING_MODAL'})
        self.assertEqual(self.op.reach, 3)
        self.assertIn("n = 3", ctx.area.header)
        modal(self.op, ctx, _Event('WHEELDOWNMOUSE', ctrl=True))
        self.assertEqual(self.op.shape, -1)
        self.assertIn("k = -1", ctx.area.header)
        for _ in range(5):
            modal(self.op, ctx, _Event('WHEELDOWNMOUSE'))
        self.assertEqual(self.op.reach, 0, "n never goes below 0")
        modal(self.op, ctx, _Event('WHEELUPMOUSE'))
        expected = warp.pull(self.rest, self.edges, [self.centre], (0, 0, 0.4), 1, -1)
        self.assertClose(self._edit_positions(), expected)
        self.assertEqual(modal(self.op, ctx, _Event('RET')), {'FINISHED'})
        self.assertIsNone(ctx.area.header)
        bpy.ops.object.mode_set(mode='OBJECT')
        self.assertClose(rest_positions(self.obj), expected)

    def test_escape_and_right_click_restore(self):
        for key in ('ESC', 'RIGHTMOUSE'):
            self.scene = reset_scene()
            ctx = self._start()
            self.cls.modal(self.op, ctx, _Event('WHEELUPMOUSE'))
            self.assertNotClose(self._edit_positions(), self.rest)
            self.assertEqual(self.cls.modal(self.op, ctx, _Event(key)), {'CANCELLED'})
            self.assertClose(self._edit_positions(), self.rest, msg=key)
            bpy.ops.object.mode_set(mode='OBJECT')
            self.assertClose(rest_positions(self.obj), self.rest, msg=key)


if __name__ == "__main__":
    unittest.main()
