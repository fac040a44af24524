# SPDX-License-Identifier: GPL-3.0-or-later
"""FFD with real Blender lattices (techniques §5): the evaluated mesh equals the numpy core's
trivariate Bernstein map of the lattice's world-space control points, for keyframed
points, lattice shape keys, a moving tool (a), an object moving through the tool (b),
simulated points (c), drag-a-point, resolution changes, continuity, hierarchy and the
deformation tool made of two lattices."""

import math
import os
import tempfile
import unittest

import bpy
import numpy as np
from mathutils import Matrix

from tests.blender.support import (
    ADDON_MODULE, MorphTestCase, activate, add_cylinder, add_deformer, addon_module, core,
    evaluated_positions, live, rest_positions, select_only, settle,
)


def lattice_grid(lat_obj, attr="co_deform", depsgraph=None):
    """(u, v, w, 3) lattice-space points read straight from Blender (first axis fastest)."""
    src = lat_obj.evaluated_get(depsgraph) if depsgraph is not None else lat_obj
    data = src.data
    u, v, w = data.points_u, data.points_v, data.points_w
    flat = np.array([getattr(p, attr)[:] for p in data.points], dtype=np.float64)
    return flat.reshape(w, v, u, 3).transpose(2, 1, 0, 3)


def world(matrix, points):
    m = np.array(matrix)
    return points @ m[:3, :3].T + m[:3, 3]


def lattice_frame(lat_obj, matrix=None):
    """(P0, S, T, U) of a lattice's rest box in world space, read from its data."""
    m = np.array(lat_obj.matrix_world if matrix is None else matrix)
    rest_grid = lattice_grid(lat_obj, "co").reshape(-1, 3)
    lo, hi = rest_grid.min(0), rest_grid.max(0)
    origin = m[:3, :3] @ lo + m[:3, 3]
    return (origin, *(m[:3, :3][:, i] * (hi - lo)[i] for i in range(3)))


def expected_ffd(obj, rest, lat_obj, control_from=None, depsgraph=None):
    """W^-1 X(local_coords(W p)) computed here from the lattice's data and the core."""
    ffd = core("ffd")
    depsgraph = depsgraph or bpy.context.evaluated_depsgraph_get()
    lat_eval = lat_obj.evaluated_get(depsgraph)
    m = np.array(lat_eval.matrix_world)
    origin, s, t, u = lattice_frame(lat_obj, m)
    control = world(m, lattice_grid(control_from or lat_obj, depsgraph=depsgraph))
    w = np.array(obj.matrix_world)
    pw = world(w, rest)
    stu = ffd.local_coords(pw, origin, s, t, u)
    inside = np.all((stu >= 0) & (stu <= 1), axis=1)
    out = pw.copy()
    out[inside] = ffd.deform(stu[inside], control)
    inv = np.linalg.inv(w)
    return world(inv, out)


def unit_to_lattice(lat_obj, value):
    """A position given in the unit box [-0.5, 0.5]^3, in the lattice's own space (the
    rest grid's spacing depends on how the lattice was made)."""
    rest = lattice_grid(lat_obj, "co").reshape(-1, 3)
    lo, hi = rest.min(0), rest.max(0)
    return tuple((np.asarray(value) + 0.5) * (hi - lo) + lo)


def deformed_region_centre(rest, got):
    """Mean rest height of the vertices that moved."""
    moved = np.linalg.norm(got - rest, axis=1) > 1e-4
    assert moved.any(), "nothing moved"
    return float(rest[moved, 2].mean())


def set_point(lat_obj, i, j, k, value):
    """Move control point (i, j, k) to ``value`` given in unit-box coordinates."""
    data = lat_obj.data
    u, v = data.points_u, data.points_v
    data.points[i + j * u + k * u * v].co_deform = unit_to_lattice(lat_obj, value)


def point_index(lat_obj, i, j, k):
    data = lat_obj.data
    return i + j * data.points_u + k * data.points_u * data.points_v


def point_path(lat_obj, i, j, k):
    data = lat_obj.data
    return f"points[{i + j * data.points_u + k * data.points_u * data.points_v}].co_deform"


def add_column(depth=6.0, cuts=12, name=None):
    """A cylinder with rings all along its height (a plain cylinder has only two)."""
    obj = add_cylinder(vertices=24, depth=depth, name=name)
    bpy.ops.object.mode_set(mode='EDIT')
    bpy.ops.mesh.select_all(action='SELECT')
    bpy.ops.mesh.subdivide(number_cuts=cuts)
    bpy.ops.object.mode_set(mode='OBJECT')
    return obj


class FFDTestCase(MorphTestCase):
    atol = 2e-5

    def add_ffd(self, obj=None, resolution=(4, 4, 4), **kw):
        obj = obj or bpy.context.object
        activate(obj)
        self.assertEqual(bpy.ops.morph.add_ffd(resolution=resolution, **kw), {'FINISHED'})
        d = obj.morph.deformers[obj.morph.active_index]
        return d, d.lattice_object


class TestAddAndKeyframes(FFDTestCase):

    def test_add_ffd_fits_a_real_lattice_and_is_identity_at_rest(self):
        obj = add_cylinder(vertices=16, depth=2.0)
        obj.location = (1.0, 2.0, 0.5)
        obj.rotation_euler = (0.3, 0.2, 0.1)
        rest = rest_positions(obj)
        d, lat = self.add_ffd(obj, resolution=(3, 4, 5))
        self.assertEqual(d.kind, 'FFD')
        self.assertEqual(lat.type, 'LATTICE')
        self.assertEqual((lat.data.points_u, lat.data.points_v, lat.data.points_w), (3, 4, 5))
        self.assertClose(evaluated_positions(obj), rest, atol=1e-5)
        ffd = core("ffd")
        # Every vertex is inside the fitted box, which hugs the mesh (2 % margin).
        stu = ffd.local_coords(world(np.array(obj.matrix_world), rest), *lattice_frame(lat))
        self.assertTrue(np.all((stu > 0) & (stu < 1)))
        self.assertLess(stu.min(), 0.02)
        self.assertGreater(stu.max(), 0.98)

    def test_add_ffd_in_edit_mode_fits_the_selection(self):
        ffd = core("ffd")
        obj = add_column(depth=4.0, cuts=8)
        rest = rest_positions(obj)
        top = [i for i, c in enumerate(rest) if c[2] > 1.2]
        select_only(obj, top)
        bpy.ops.object.mode_set(mode='EDIT')
        self.assertEqual(bpy.ops.morph.add_ffd(resolution=(3, 3, 3), fit='SELECTION'),
                         {'FINISHED'})
        bpy.ops.object.mode_set(mode='OBJECT')
        lat = obj.morph.deformers[0].lattice_object
        stu = ffd.local_coords(world(np.array(obj.matrix_world), rest), *lattice_frame(lat))
        inside = np.all((stu >= 0) & (stu <= 1), axis=1)
        self.assertTrue(inside[top].all(), "every selected vertex is in the box")
        self.assertLess(inside.sum(), len(rest) * 0.6, "the box fits the selection, not the object")

    def test_keyframed_lattice_points(self):
        obj = add_cylinder(vertices=16, depth=2.0)
        rest = rest_positions(obj)
        d, lat = self.add_ffd(obj)
        for (i, j, k) in ((1, 1, 3), (2, 2, 3), (3, 0, 2)):
            path = point_path(lat, i, j, k)
            lat.data.keyframe_insert(path, frame=1)
            p = lat.data.points[int(path[7:path.index("]")])]
            p.co_deform = (p.co_deform[0] * 1.8, p.co_deform[1] * 1.8, p.co_deform[2] + 0.3)
            lat.data.keyframe_insert(path, frame=11)
        seen = []
        for frame in (1, 6, 11):
            self.scene.frame_set(frame)
            got = evaluated_positions(obj)
            self.assertClose(got, expected_ffd(obj, rest, lat), msg=f"frame {frame}")
            seen.append(got)
        self.assertNotClose(seen[0], seen[2])
        self.assertClose(seen[0], rest, atol=1e-5)

    def test_editing_lattice_points_updates_live_and_shape_keys_animate(self):
        obj = add_cylinder(vertices=12)
        rest = rest_positions(obj)
        d, lat = self.add_ffd(obj, resolution=(2, 2, 3))
        set_point(lat, 0, 0, 2, (-0.9, -0.9, 0.7))
        settle()
        self.assertClose(evaluated_positions(obj), expected_ffd(obj, rest, lat))
        lat.shape_key_add(name="Basis", from_mix=False)
        key = lat.shape_key_add(name="Squash", from_mix=False)
        for p in key.data:
            p.co = (p.co[0] * 1.5, p.co[1] * 1.5, p.co[2] * 0.5)
        key.value = 0.0
        key.keyframe_insert("value", frame=1)
        key.value = 1.0
        key.keyframe_insert("value", frame=5)
        self.scene.frame_set(5)
        got = evaluated_positions(obj)
        self.assertClose(got, expected_ffd(obj, rest, lat))
        self.assertLess(got[:, 2].max(), rest[:, 2].max() * 0.8, "the shape key squashes")

    def test_sheared_lattice_from_parenting(self):
        """A non-uniformly scaled parent and a rotated lattice give a sheared, non-orthogonal
        box; the deformation follows the seed's non-orthogonal local coordinates."""
        obj = add_column(depth=2.0, cuts=4)
        rest = rest_positions(obj)
        d, lat = self.add_ffd(obj, resolution=(3, 3, 3))
        bpy.ops.object.empty_add()
        parent = bpy.context.object
        parent.scale = (1.0, 2.5, 1.0)
        lat.parent = parent
        lat.rotation_euler = (0.0, 0.0, math.radians(35))
        lat.scale = tuple(x * 1.4 for x in lat.scale)
        bpy.context.view_layer.update()
        m = np.array(lat.matrix_world)[:3, :3]
        self.assertGreater(abs(float(np.dot(m[:, 0], m[:, 1]))), 0.1, "the box is sheared")
        set_point(lat, 2, 1, 1, (0.8, 0.1, 0.0))
        settle()
        got = evaluated_positions(obj)
        self.assertClose(got, expected_ffd(obj, rest, lat))
        self.assertNotClose(got, rest)

    def test_save_reopen_keeps_everything(self):
        obj = add_cylinder(vertices=12, name="Keep")
        d, lat = self.add_ffd(obj)
        set_point(lat, 3, 3, 3, (0.9, 0.9, 0.9))
        settle()
        before = evaluated_positions(obj)
        self.assertNotClose(before, rest_positions(obj))
        lattice_name = lat.name
        path = os.path.join(tempfile.mkdtemp(), "ffd.blend")
        bpy.ops.wm.save_as_mainfile(filepath=path)
        bpy.ops.wm.open_mainfile(filepath=path)
        obj = bpy.data.objects["Keep"]
        lat = obj.morph.deformers[0].lattice_object
        self.assertEqual(lat.name, lattice_name)
        self.assertClose(evaluated_positions(obj), before)
        # Still live after loading: an edit re-evaluates.
        set_point(lat, 0, 0, 0, (-0.9, -0.9, -0.9))
        settle()
        self.assertClose(evaluated_positions(obj), expected_ffd(obj, rest_positions(obj), lat))
        self.assertNotClose(evaluated_positions(obj), before)

    def test_falloff_outside_the_box(self):
        ffd = core("ffd")
        obj = add_column(depth=4.0, cuts=10)
        rest = rest_positions(obj)
        d, lat = self.add_ffd(obj, resolution=(3, 3, 3))
        lat.scale.z *= 0.4                  # the column sticks out above and below
        set_point(lat, 1, 1, 2, (0.0, 0.0, 0.9))
        set_point(lat, 2, 1, 2, (0.9, 0.0, 0.9))
        d.ffd_outside = 'FALLOFF'
        d.ffd_falloff = 0.8
        settle()
        w = np.array(obj.matrix_world)
        m = np.array(lat.matrix_world)
        control = world(m, lattice_grid(lat))
        expected_world = ffd.apply(world(w, rest), *lattice_frame(lat), control,
                                   outside='FALLOFF', falloff=0.8)
        expected = world(np.linalg.inv(w), expected_world)
        got = evaluated_positions(obj)
        self.assertClose(got, expected)
        outside = np.abs(rest[:, 2]) > 0.45 * 4.0 * 0.4 * 1.05
        self.assertTrue(np.any(np.linalg.norm(got[outside] - rest[outside], axis=1) > 1e-3),
                        "vertices just outside follow the box surface")


class TestThreeWaysToAnimate(FFDTestCase):

    def _bulge_tool(self, obj):
        d, lat = self.add_ffd(obj, resolution=(3, 3, 3))
        set_point(lat, 1, 1, 1, (0.0, 0.0, 0.0))
        for i in range(3):
            for j in range(3):
                for k in (1,):
                    if (i, j) != (1, 1):
                        set_point(lat, i, j, k, ((i - 1) * 0.9, (j - 1) * 0.9, 0.0))
        settle()
        return d, lat

    def test_a_tool_moves_over_the_object(self):
        obj = add_column()
        rest = rest_positions(obj)
        d, lat = self._bulge_tool(obj)
        lat.scale.z *= 0.3
        lat.location.z = -1.5
        lat.keyframe_insert("location", frame=1)
        lat.location.z = 1.5
        lat.keyframe_insert("location", frame=9)
        centres = []
        for frame in (1, 5, 9):
            self.scene.frame_set(frame)
            got = evaluated_positions(obj)
            self.assertClose(got, expected_ffd(obj, rest, lat), msg=f"frame {frame}")
            centres.append(deformed_region_centre(rest, got))
        self.assertLess(centres[0] + 2.0, centres[2], "the bulge travels up with the tool")

    def test_b_object_moves_through_the_tool(self):
        obj = add_column()
        rest = rest_positions(obj)
        d, lat = self._bulge_tool(obj)
        lat.scale.z *= 0.3                  # a short tool, fixed in the world
        obj.location.z = 1.5
        obj.keyframe_insert("location", frame=1)
        obj.location.z = -1.5
        obj.keyframe_insert("location", frame=9)
        centres = []
        for frame in (1, 5, 9):
            self.scene.frame_set(frame)
            got = evaluated_positions(obj)
            self.assertClose(got, expected_ffd(obj, rest, lat), msg=f"frame {frame}")
            centres.append(deformed_region_centre(rest, got))
        self.assertLess(centres[0] + 2.0, centres[2],
                        "as the object sinks through the tool, the deformed region climbs it")

    def test_c_simulation_is_deterministic_and_lags(self):
        obj = add_cylinder(vertices=12)
        d, lat = self.add_ffd(obj, resolution=(2, 2, 2))
        lat.location = (0.0, 0.0, 0.0)
        lat.keyframe_insert("location", frame=1)
        lat.keyframe_insert("location", frame=5)
        lat.location = (0.0, 0.0, 2.0)
        lat.keyframe_insert("location", frame=6)
        activate(obj)

        def run():
            self.assertEqual(bpy.ops.morph.ffd_simulate(frame_start=1, frame_end=72,
                                                        stiffness=80.0, damping=6.0), {'FINISHED'})
            frames = {}
            for f in (6, 8, 12, 72):
                self.scene.frame_set(f)
                frames[f] = lattice_grid(lat).copy()
            return frames

        first = run()
        second = run()   # re-simulating reads the user's keys again: no compounding
        for f in first:
            np.testing.assert_array_equal(first[f], second[f])
        self.assertEqual(lat.data.animation_data.action.name, f"{lat.data.name} (simulated)")
        rest = lattice_grid(lat, "co")
        # Just after the jump the points lag behind (they are still low in lattice space).
        self.assertLess(first[6][..., 2].mean(), rest[..., 2].mean() - 0.1)
        # The lag settles.
        self.assertClose(first[72], rest, atol=0.01)



class TestFewPointsMoved(FFDTestCase):
    """Points left at their rest place are exactly the undeformed lattice's (Blender keeps
    both in float32): the core then sums over the moved points alone, bound or streamed."""

    def test_unmoved_points_are_the_rest_lattice_exactly(self):
        obj = add_column()
        rest = rest_positions(obj)
        d, lat = self.add_ffd(obj, resolution=(4, 4, 4))
        lat.rotation_euler = (0.2, 0.1, 0.3)       # float32 rounding in every point
        lat.location = (0.1, -0.05, 0.2)
        set_point(lat, 1, 2, 1, (0.1, 0.4, 0.3))
        settle()
        kind = addon_module("operators.kinds").KINDS['FFD']
        depsgraph = bpy.context.evaluated_depsgraph_get()
        origin, s, t, u, control = kind.tool(d, depsgraph)
        exact = core("ffd").lattice_points(origin, s, t, u, 3, 3, 3)
        moved = np.zeros((4, 4, 4), dtype=bool)
        moved[1, 2, 1] = True
        np.testing.assert_array_equal(control[~moved], exact[~moved])
        self.assertGreater(np.abs(control[1, 2, 1] - exact[1, 2, 1]).max(), 0.1)
        # so the core sums over that one point alone
        kernel = core("ffd._kernel")
        disp = kernel.Displacement(control - exact, np.float32)
        self.assertTrue(disp.sparse)
        self.assertEqual(disp.points.tolist(), [[1, 2, 1]])
        # Blender's own rest points are not exactly there (float32): without the snap they
        # would count as displaced
        blender_rest = world(np.array(lat.matrix_world), lattice_grid(lat, "co"))
        self.assertGreater(np.abs(blender_rest - exact).max(), 0.0)
        self.assertClose(evaluated_positions(obj), expected_ffd(obj, rest, lat))
        # the tool moving over the object (streamed every frame): the same map
        lat.keyframe_insert("location", frame=1)
        lat.location.z += 0.7
        lat.keyframe_insert("location", frame=5)
        for frame in (2, 3, 5):
            self.scene.frame_set(frame)
            self.assertClose(evaluated_positions(obj), expected_ffd(obj, rest, lat),
                             msg=f"frame {frame}")


class TestSimulationCancel(FFDTestCase):

    def test_escape_during_the_modal_run_changes_nothing(self):
        import types
        obj = add_cylinder(vertices=12)
        d, lat = self.add_ffd(obj, resolution=(2, 2, 2))
        lat.keyframe_insert("location", frame=1)
        lat.location.z += 1.0
        lat.keyframe_insert("location", frame=10)
        activate(obj)
        self.scene.frame_set(4)
        before = lattice_grid(lat).copy()
        cls = bpy.types.MORPH_OT_ffd_simulate
        op = types.SimpleNamespace(frame_start=1, frame_end=30, mass=1.0, stiffness=60.0,
                                   damping=4.0, gravity=(0.0, 0.0, 0.0), substeps=8,
                                   report=lambda *a: None)
        for name in ("_frames", "_start", "_step", "_abort", "_finish"):
            setattr(op, name, types.MethodType(getattr(cls, name), op))
        for name in ("step_errors", "failure_prefix", "cancel_message", "steps_per_tick"):
            setattr(op, name, getattr(cls, name))
        op._end_modal = lambda context: None
        self.assertTrue(op._start(bpy.context))
        for _ in range(3):
            op._step(bpy.context)
        event = types.SimpleNamespace(type='ESC', value='PRESS')
        self.assertEqual(cls.modal(op, bpy.context, event), {'CANCELLED'})
        self.assertEqual(self.scene.frame_current, 4)
        self.assertFalse(any(a.name.endswith("(simulated)") for a in bpy.data.actions))
        self.assertClose(lattice_grid(lat), before)


class TestDragAndResolution(FFDTestCase):

    def test_drag_a_point_lands_exactly(self):
        obj = add_cylinder(vertices=16)
        d, lat = self.add_ffd(obj)
        settle()
        target = np.array(obj.matrix_world @ obj.data.vertices[5].co) + (0.2, -0.1, 0.3)
        op = bpy.ops.morph.ffd_drag_points
        result = op(targets=[{"name": "", "index": 5, "target": tuple(target)},
                             {"name": "", "index": 17, "target": tuple(np.array(
                                 obj.matrix_world @ obj.data.vertices[17].co))}])
        self.assertEqual(result, {'FINISHED'})
        settle()
        got = world(np.array(obj.matrix_world), evaluated_positions(obj))
        self.assertLess(np.linalg.norm(got[5] - target), 1e-6)
        self.assertLess(np.linalg.norm(got[17] - np.array(obj.matrix_world @ obj.data.vertices[17].co)), 1e-5)

    def test_resolution_change_keeps_the_deformation(self):
        obj = add_cylinder(vertices=16)
        rest = rest_positions(obj)
        d, lat = self.add_ffd(obj, resolution=(2, 3, 3))
        set_point(lat, 1, 1, 2, (0.8, 0.3, 0.9))
        settle()
        before = evaluated_positions(obj)
        activate(obj)
        self.assertEqual(bpy.ops.morph.ffd_set_resolution(resolution=(4, 5, 6)), {'FINISHED'})
        self.assertEqual((lat.data.points_u, lat.data.points_v, lat.data.points_w), (4, 5, 6))
        self.assertClose(evaluated_positions(obj), before, atol=1e-5)
        self.assertClose(evaluated_positions(obj), expected_ffd(obj, rest, lat))


class TestCompositionHierarchyTools(FFDTestCase):

    def test_sequential_bulge_then_bend(self):
        obj = add_cylinder(vertices=16, depth=3.0)
        rest = rest_positions(obj)
        d1, bulge = self.add_ffd(obj, resolution=(3, 3, 3))
        set_point(bulge, 2, 1, 1, (1.0, 0.0, 0.0))
        d2, bend = self.add_ffd(obj, resolution=(2, 2, 4))
        for j in range(2):
            for i in range(2):
                set_point(bend, i, j, 3, (bend.data.points[0].co[0] + i + 0.8, (j - 0.5), 0.5))
        settle()
        first = expected_ffd(obj, rest, bulge)
        both = expected_ffd(obj, first, bend)
        self.assertClose(evaluated_positions(obj), both)
        self.assertNotClose(first, rest)
        self.assertNotClose(both, first)

    def test_hierarchy_child_before_parent(self):
        obj = add_column(depth=3.0)
        rest = rest_positions(obj)
        dc, child = self.add_ffd(obj, resolution=(3, 3, 3), fit='OBJECT')
        child.scale.z *= 0.5   # a fine lattice around the middle
        dp, parent = self.add_ffd(obj, resolution=(2, 2, 2))
        dc.ffd_parent = parent
        set_point(child, 2, 1, 1, (0.8, 0.0, 0.0))
        set_point(parent, 1, 1, 1, (0.9, 0.9, 0.9))
        settle()
        self.assertIsNone(live().status(obj, dc))
        fine = expected_ffd(obj, rest, child)
        self.assertClose(evaluated_positions(obj), expected_ffd(obj, fine, parent))
        # The parent changes later: the fine edit rides along (still parent(child(v))).
        set_point(parent, 1, 1, 1, (0.5, 0.7, 1.2))
        settle()
        self.assertClose(evaluated_positions(obj), expected_ffd(obj, fine, parent))
        # Wrong order is refused with a message.
        obj.morph.active_index = 1
        bpy.ops.morph.move_deformer(direction='UP')
        settle()
        self.assertIn("parent", live().status(obj, obj.morph.deformers[1]))

    def test_deformation_tool_from_two_lattices(self):
        obj = add_cylinder(vertices=16)
        rest = rest_positions(obj)
        d, initial = self.add_ffd(obj, resolution=(3, 3, 3))
        final = initial.copy()
        final.data = initial.data.copy()
        self.scene.collection.objects.link(final)
        final.location.x += 5.0            # placed anywhere
        set_point(final, 1, 1, 2, (0.0, 0.0, 1.0))
        d.ffd_final = final
        settle()
        self.assertClose(evaluated_positions(obj), expected_ffd(obj, rest, initial, control_from=final))
        self.assertNotClose(evaluated_positions(obj), rest)


class TestContinuity(FFDTestCase):

    def test_join_c1_and_keep_enforcing(self):
        ffd = core("ffd")
        ffd_ops = addon_module("operators.ffd_ops")
        a = ffd_ops.new_lattice("A", (4, 3, 3), Matrix.Identity(4), self.scene.collection)
        b = ffd_ops.new_lattice("B", (3, 3, 3),
                                Matrix.Translation((1.5, 0, 0)) @ Matrix.Diagonal((2, 1, 1, 1)),
                                self.scene.collection)
        rng = np.random.default_rng(3)
        for lat in (a, b):
            for p in lat.data.points:
                p.co_deform = tuple(np.array(p.co) + rng.normal(0, 0.02, 3))
        bpy.context.view_layer.update()
        for o in self.scene.objects:
            o.select_set(o in (a, b))
        bpy.context.view_layer.objects.active = a
        self.assertEqual(bpy.ops.morph.ffd_join_lattices(order='C1', axis='X'), {'FINISHED'})

        def jumps():
            wa = world(np.array(a.matrix_world), lattice_grid(a))
            wb = world(np.array(b.matrix_world), lattice_grid(b))
            return ffd.continuity_jump(wa, wb, 0, lengths=(1.0, 2.0))

        pos, der = jumps()
        self.assertLess(pos, 1e-6)
        self.assertLess(der, 1e-5)
        # Edit A: B follows.
        a.data.points[3].co_deform = unit_to_lattice(a, (0.7, -0.4, -0.2))
        settle()
        pos, der = jumps()
        self.assertLess(pos, 1e-6)
        self.assertLess(der, 1e-5)

    def test_kept_while_the_followed_lattice_is_animated(self):
        ffd = core("ffd")
        ffd_ops = addon_module("operators.ffd_ops")
        a = ffd_ops.new_lattice("A", (3, 3, 3), Matrix.Identity(4), self.scene.collection)
        b = ffd_ops.new_lattice("B", (3, 3, 3), Matrix.Translation((1.0, 0, 0)),
                                self.scene.collection)
        for o in self.scene.objects:
            o.select_set(True)
        bpy.context.view_layer.objects.active = a
        self.assertEqual(bpy.ops.morph.ffd_join_lattices(order='C1', axis='X'), {'FINISHED'})
        path = point_path(a, 1, 1, 1)
        a.data.keyframe_insert(path, frame=1)
        set_point(a, 1, 1, 1, (0.3, 0.2, 0.1))
        a.data.keyframe_insert(path, frame=10)
        for frame in (5, 10):
            self.scene.frame_set(frame)
            wa = world(np.array(a.matrix_world), lattice_grid(a))
            wb = world(np.array(b.matrix_world), lattice_grid(b))
            pos, der = ffd.continuity_jump(wa, wb, 0)
            self.assertLess(pos, 1e-6, f"frame {frame}")
            self.assertLess(der, 1e-5, f"frame {frame}")

    def test_mismatched_faces_are_refused(self):
        ffd_ops = addon_module("operators.ffd_ops")
        a = ffd_ops.new_lattice("A", (3, 3, 3), Matrix.Identity(4), self.scene.collection)
        b = ffd_ops.new_lattice("B", (3, 3, 3), Matrix.Translation((1.5, 0, 0))
                                @ Matrix.Diagonal((2, 2, 2, 1)), self.scene.collection)
        for o in self.scene.objects:
            o.select_set(True)
        bpy.context.view_layer.objects.active = a
        with self.assertRaises(RuntimeError) as caught:
            bpy.ops.morph.ffd_join_lattices(order='C0', axis='X')
        self.assertIn("do not share a face", str(caught.exception))

    def test_not_adjacent_is_refused(self):
        ffd_ops = addon_module("operators.ffd_ops")
        a = ffd_ops.new_lattice("A", (3, 3, 3), Matrix.Identity(4), self.scene.collection)
        b = ffd_ops.new_lattice("B", (3, 3, 3), Matrix.Translation((3.0, 0, 0)), self.scene.collection)
        for o in self.scene.objects:
            o.select_set(True)
        bpy.context.view_layer.objects.active = a
        with self.assertRaises(RuntimeError) as caught:
            bpy.ops.morph.ffd_join_lattices(order='C0', axis='X')
        self.assertIn("do not share a face", str(caught.exception))


class TestRenderAndEditMode(FFDTestCase):

    def test_animation_render_of_a_reopened_file_applies_the_ffd(self):
        import json
        import subprocess
        import sys
        import textwrap
        obj = add_column(depth=2.0, cuts=6, name="Pillar")
        rest = rest_positions(obj)
        d, lat = self.add_ffd(obj, resolution=(3, 3, 3))
        path = point_path(lat, 2, 1, 2)
        lat.data.keyframe_insert(path, frame=1)
        set_point(lat, 2, 1, 2, (0.9, 0.0, 0.6))
        lat.data.keyframe_insert(path, frame=13)
        expected = {}
        for frame in (1, 7, 13):
            self.scene.frame_set(frame)
            expected[frame] = expected_ffd(obj, rest, lat)
        tmp = tempfile.mkdtemp()
        scene = self.scene
        bpy.ops.object.camera_add(location=(0, -8, 0), rotation=(math.pi / 2, 0, 0))
        scene.camera = bpy.context.object
        scene.render.engine = 'BLENDER_WORKBENCH'
        scene.render.resolution_x = scene.render.resolution_y = 16
        scene.render.filepath = os.path.join(tmp, "f_")
        scene.frame_start, scene.frame_end, scene.frame_step = 1, 13, 6
        scene.frame_set(4)
        blend = os.path.join(tmp, "ffd_render.blend")
        bpy.ops.wm.save_as_mainfile(filepath=blend)
        out = os.path.join(tmp, "seen.json")
        script = textwrap.dedent(f"""
            import bpy, json, os, numpy as np
            bpy.ops.preferences.addon_enable(module={ADDON_MODULE!r})
            bpy.ops.wm.open_mainfile(filepath={blend!r})
            seen = {{}}
            def grab(scene, depsgraph=None):
                obj = bpy.data.objects["Pillar"]
                kb = obj.data.shape_keys.key_blocks[obj.morph.live_key]
                co = np.empty(len(kb.points) * 3, np.float32)
                kb.points.foreach_get("co", co)
                seen[str(scene.frame_current)] = co.tolist()
            bpy.app.handlers.render_post.append(grab)
            bpy.ops.render.render(animation=True)
            json.dump(seen, open({out!r}, "w"))
            os._exit(0)
        """)
        proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                              timeout=600)
        self.assertEqual(proc.returncode, 0, proc.stderr[-2000:])
        seen = json.load(open(out))
        for frame in (1, 7, 13):
            got = np.array(seen[str(frame)]).reshape(-1, 3)
            self.assertClose(got, expected[frame], msg=f"rendered frame {frame}")
        self.assertNotClose(expected[13], expected[1])

    def test_editing_the_lattice_in_edit_mode(self):
        obj = add_column(depth=2.0, cuts=4)
        rest = rest_positions(obj)
        d, lat = self.add_ffd(obj, resolution=(3, 3, 3))
        settle()
        activate(lat)
        bpy.ops.object.mode_set(mode='EDIT')
        for p in lat.data.points:
            p.select = False
        lat.data.points[point_index(lat, 2, 1, 1)].select = True
        bpy.ops.transform.translate(value=(0.6, 0.0, 0.0))
        settle()
        self.assertIsNone(live().status(obj, d))
        self.assertNotClose(evaluated_positions(obj), rest, msg="the mesh follows the edit")
        bpy.ops.object.mode_set(mode='OBJECT')
        settle()
        self.assertClose(evaluated_positions(obj), expected_ffd(obj, rest, lat))


class TestFFDBadInput(FFDTestCase):

    def test_deleted_lattice(self):
        obj = add_cylinder()
        rest = rest_positions(obj)
        d, lat = self.add_ffd(obj)
        set_point(lat, 0, 0, 0, (-2.0, -2.0, -2.0))
        settle()
        activate(lat)
        bpy.ops.object.delete()        # as in the UI: the deformer still holds it
        settle()
        self.assertIn("in no scene", live().status(obj, d))
        self.assertClose(evaluated_positions(obj), rest)
        bpy.data.objects.remove(d.lattice_object)
        settle()
        self.assertIn("no lattice", live().status(obj, d))

    def test_drag_refused_with_strength_or_shape_keys(self):
        obj = add_cylinder()
        d, lat = self.add_ffd(obj)
        d.strength = 0.5
        settle()
        activate(obj)
        with self.assertRaises(RuntimeError) as caught:
            bpy.ops.morph.ffd_drag_points(targets=[{"name": "", "index": 0, "target": (0, 0, 0)}])
        self.assertIn("Strength 1", str(caught.exception))
        d.strength = 1.0
        lat.shape_key_add(name="Basis", from_mix=False)
        self.assertFalse(bpy.ops.morph.ffd_drag_points.poll())
        self.assertFalse(bpy.ops.morph.ffd_simulate.poll())

    def test_simulation_keeps_the_objects_own_action_and_nla(self):
        obj = add_cylinder()
        d, lat = self.add_ffd(obj, resolution=(2, 2, 2))
        lat.keyframe_insert("location", frame=1)
        lat.location.z += 1.0
        lat.keyframe_insert("location", frame=8)
        object_action = lat.animation_data.action
        name = object_action.name
        activate(obj)
        self.assertEqual(bpy.ops.morph.ffd_simulate(frame_start=1, frame_end=12), {'FINISHED'})
        self.assertEqual(object_action.name, name, "the lattice object's action is untouched")
        self.assertNotEqual(lat.data.animation_data.action, object_action)
        curves = [fc for fcs in addon_module("operators.animpaths").fcurve_collections(lat)
                  for fc in fcs if fc.data_path == "location"]
        self.assertEqual({len(fc.keyframe_points) for fc in curves}, {2})

    def test_zero_size_axis_and_nan_points(self):
        obj = add_cylinder()
        rest = rest_positions(obj)
        d, lat = self.add_ffd(obj)
        set_point(lat, 3, 3, 3, (0.8, 0.8, 0.8))
        settle()
        good = evaluated_positions(obj)
        set_point(lat, 1, 1, 1, (float("nan"), 0.0, 0.0))
        settle()
        self.assertIn("non-finite", live().status(obj, d))
        self.assertClose(evaluated_positions(obj), good, msg="last good result kept")
        set_point(lat, 1, 1, 1, (0.0, 0.0, 0.0))
        lat.scale.x = 0.0
        settle()
        self.assertIsNotNone(live().status(obj, d))
        self.assertClose(evaluated_positions(obj), rest)

    def test_mesh_outside_and_too_many_points(self):
        obj = add_cylinder()
        rest = rest_positions(obj)
        d, lat = self.add_ffd(obj)
        lat.location.x += 10.0
        settle()
        self.assertIn("No vertex", live().status(obj, d))
        self.assertClose(evaluated_positions(obj), rest)
        ffd = core("ffd")
        lat.location.x -= 10.0
        lat.data.points_u = ffd.MAX_DEGREE + 2
        settle()
        self.assertIn("most supported", live().status(obj, d))



class TestHierarchyWithKeptOutputs(FFDTestCase):
    """A child FFD's output is kept between evaluations (per-deformer reuse): a change of
    the FFDs after it that breaks its hierarchy still reports, as a full evaluation does."""

    def test_disabled_or_retargeted_parent_is_reported(self):
        obj = add_column(depth=3.0)
        dc, child = self.add_ffd(obj, resolution=(3, 3, 3), fit='OBJECT')
        child.scale.z *= 0.5
        dp, parent = self.add_ffd(obj, resolution=(2, 2, 2))
        dc.ffd_parent = parent
        set_point(child, 2, 1, 1, (0.8, 0.0, 0.0))
        settle()
        self.assertIsNone(live().status(obj, dc))
        other = bpy.data.objects.new("Other", bpy.data.lattices.new("Other"))
        self.scene.collection.objects.link(other)
        dp.lattice_object = other
        settle()
        self.assertIn("parent", live().status(obj, dc) or "")
        dp.lattice_object = parent
        settle()
        self.assertIsNone(live().status(obj, dc))
        dp.enabled = False
        settle()
        self.assertIn("parent", live().status(obj, dc) or "")


if __name__ == "__main__":
    unittest.main()
