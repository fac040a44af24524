# SPDX-License-Identifier: GPL-3.0-or-later
"""2D grid (a flat Blender Lattice) and polyline (a Poly curve) deformers: the evaluated
mesh equals the numpy core's bilinear grid map and polyline reconstruction, in the control
object's local XY plane, with the normal coordinate carried unchanged (techniques §2 and 3)."""

import math
import os
import tempfile
import unittest

import bpy
import numpy as np

from tests.blender.support import (
    MorphTestCase, activate, add_cylinder, add_grid, addon_module, core, evaluated_positions,
    live,
    rest_positions, run_undoable, select_only, settle,
)


def to_space(matrix_from, matrix_to, points):
    m = np.linalg.inv(np.array(matrix_to)) @ np.array(matrix_from)
    return points @ m[:3, :3].T + m[:3, 3]


def planar_expected(obj, rest, control_obj, deform_xy):
    q = to_space(obj.matrix_world, control_obj.matrix_world, rest)
    out = q.copy()
    out[:, :2] = deform_xy(q[:, :2])
    return to_space(control_obj.matrix_world, obj.matrix_world, out)


def grid_points(lat, attr):
    d = lat.data
    flat = np.array([getattr(p, attr)[:] for p in d.points])
    return flat.reshape(d.points_v, d.points_u, 3).transpose(1, 0, 2)


def expected_grid(obj, rest, lat):
    grid2d = core("grid2d")
    rest_grid = grid_points(lat, "co")[:, :, :2]
    u, v = rest_grid.shape[:2]
    origin = rest_grid[0, 0]
    cell = (rest_grid[-1, -1] - origin) / (u - 1, v - 1)
    control = grid_points(lat, "co_deform")[:, :, :2]
    return planar_expected(obj, rest, lat, lambda xy: grid2d.deform(
        grid2d.bind(xy, origin, cell, (u - 1, v - 1)), control))


def curve_points(curve_obj):
    return np.array([p.co[:3] for p in curve_obj.data.splines[0].points])


def world_points(matrix, points):
    m = np.array(matrix)
    return points @ m[:3, :3].T + m[:3, 3]


def rigid_frame(matrix):
    m = np.array(matrix)
    x = m[:3, 0] / np.linalg.norm(m[:3, 0])
    y = m[:3, 1] - np.dot(m[:3, 1], x) * x
    y /= np.linalg.norm(y)
    f = np.identity(4)
    f[:3, 0], f[:3, 1], f[:3, 2], f[:3, 3] = x, y, np.cross(x, y), m[:3, 3]
    return f


def expected_polyline(obj, rest, curve_obj, bound_world, frame):
    """The core's polyline map done in the rigid frame of the curve's bound plane, with
    the bound and current polylines given in world space."""
    polyline = core("polyline")
    inv = np.linalg.inv(frame)
    bound = world_points(inv, bound_world)
    now = world_points(inv, world_points(curve_obj.matrix_world, curve_points(curve_obj)))
    q = world_points(inv @ np.array(obj.matrix_world), rest)
    out = q.copy()
    out[:, :2] = polyline.deform(polyline.bind(q[:, :2], bound[:, :2]), now[:, :2])
    return world_points(np.linalg.inv(np.array(obj.matrix_world)) @ frame, out)


class TestGrid2D(MorphTestCase):

    def add(self, obj, **kw):
        activate(obj)
        self.assertEqual(bpy.ops.morph.add_grid2d(**kw), {'FINISHED'})
        d = obj.morph.deformers[obj.morph.active_index]
        return d, d.grid_object

    def test_flat_lattice_grid_keyframed_points(self):
        obj = add_grid(x=12, y=9, size=2.0)
        rest = rest_positions(obj)
        d, lat = self.add(obj, cells=(3, 2), plane='XY')
        self.assertEqual((lat.data.points_u, lat.data.points_v, lat.data.points_w), (4, 3, 1))
        self.assertClose(evaluated_positions(obj), rest, atol=1e-5)
        point = lat.data.points[1 + 1 * 4]           # an interior grid point
        path = "points[5].co_deform"
        lat.data.keyframe_insert(path, frame=1)
        point.co_deform = (point.co[0] + 0.3, point.co[1] - 0.2, point.co[2])
        lat.data.keyframe_insert(path, frame=9)
        seen = []
        for frame in (1, 5, 9):
            self.scene.frame_set(frame)
            got = evaluated_positions(obj)
            self.assertClose(got, expected_grid(obj, rest, lat), msg=f"frame {frame}")
            seen.append(got)
        self.assertNotClose(seen[0], seen[2])

    def test_plane_xz_carries_the_normal_coordinate(self):
        obj = add_cylinder(vertices=16, depth=2.0)
        rest = rest_positions(obj)
        d, lat = self.add(obj, cells=(2, 4), plane='XZ')
        lat.data.points[4].co_deform = tuple(np.array(lat.data.points[4].co) + (0.4, 0.3, 0.0))
        settle()
        got = evaluated_positions(obj)
        self.assertClose(got, expected_grid(obj, rest, lat))
        self.assertNotClose(got, rest)
        self.assertClose(got[:, 1], rest[:, 1], msg="Y (normal to XZ) unchanged")

    def test_deleted_grid_and_save_reopen(self):
        obj = add_grid(x=6, y=6, name="Sheet")
        rest = rest_positions(obj)
        d, lat = self.add(obj, cells=(2, 2))
        lat.data.points[4].co_deform = (0.5, 0.5, 0.0)
        settle()
        before = evaluated_positions(obj)
        path = os.path.join(tempfile.mkdtemp(), "grid.blend")
        bpy.ops.wm.save_as_mainfile(filepath=path)
        bpy.ops.wm.open_mainfile(filepath=path)
        obj = bpy.data.objects["Sheet"]
        self.assertClose(evaluated_positions(obj), before)
        bpy.data.objects.remove(obj.morph.deformers[0].grid_object)
        settle()
        self.assertIn("no grid", live().status(obj, obj.morph.deformers[0]))
        self.assertClose(evaluated_positions(obj), rest)

    def test_undo_add_grid(self):
        obj = add_grid(name="U")
        bpy.ops.ed.undo_push(message="start")
        run_undoable("add_grid2d", cells=(2, 2))
        self.assertEqual(len(bpy.data.objects["U"].morph.deformers), 1)
        bpy.ops.ed.undo()
        self.assertEqual(len(bpy.data.objects["U"].morph.deformers), 0)
        self.assertFalse(any(o.type == 'LATTICE' for o in bpy.data.objects))


class TestPolyline(MorphTestCase):

    def add(self, obj, **kw):
        activate(obj)
        self.assertEqual(bpy.ops.morph.add_polyline(**kw), {'FINISHED'})
        d = obj.morph.deformers[obj.morph.active_index]
        return d, d.curve_object

    def strip(self):
        obj = add_grid(x=40, y=6, size=2.0)
        obj.scale = (4.0, 0.5, 1.0)
        bpy.ops.object.transform_apply(location=False, rotation=False, scale=True)
        return obj

    def test_straight_line_keyframed_points_bend_the_strip(self):
        obj = self.strip()
        rest = rest_positions(obj)
        d, curve = self.add(obj, source='LINE', points=3)
        self.assertEqual(len(curve.data.splines[0].points), 3)
        bound = world_points(curve.matrix_world, curve_points(curve))
        plane = rigid_frame(curve.matrix_world)
        self.assertClose(evaluated_positions(obj), rest, atol=1e-5)
        end = curve.data.splines[0].points[2]
        end.keyframe_insert("co", frame=1)
        x = end.co[0]
        end.co = (x * math.cos(0.6), x * math.sin(0.6), 0.0, 1.0)   # swing the end up
        end.keyframe_insert("co", frame=11)
        for frame in (1, 6, 11):
            self.scene.frame_set(frame)
            got = evaluated_positions(obj)
            self.assertClose(got, expected_polyline(obj, rest, curve, bound, plane),
                             msg=f"frame {frame}")
        self.assertNotClose(got, rest)

    def test_from_selected_edges(self):
        obj = add_grid(x=6, y=6, size=2.0)
        mesh = obj.data
        y0 = mesh.vertices[0].co.y
        row = [v.index for v in mesh.vertices if abs(v.co.y - y0) < 1e-6]
        select_only(obj, row)
        for e in mesh.edges:
            e.select = all(i in row for i in e.vertices)
        bpy.ops.object.mode_set(mode='EDIT')
        d, curve = self.add(obj, source='EDGES')
        bpy.ops.object.mode_set(mode='OBJECT')
        self.assertEqual(len(curve.data.splines[0].points), len(row))
        self.assertEqual(len(d.polyline_rest), len(row))
        self.assertClose(evaluated_positions(obj), rest_positions(obj), atol=1e-5)

    def test_rebind_needed_when_points_change_and_bad_curves(self):
        obj = self.strip()
        rest = rest_positions(obj)
        d, curve = self.add(obj, points=4)
        curve.data.splines[0].points.add(1)
        settle()
        self.assertIn("needs bind", live().status(obj, d).lower())
        self.assertClose(evaluated_positions(obj), rest)
        activate(obj)
        self.assertEqual(bpy.ops.morph.bind_deformer(), {'FINISHED'})
        self.assertEqual(len(d.polyline_rest), 5)
        curve.data.splines[0].type = 'BEZIER'
        settle()
        self.assertIn("Poly spline", live().status(obj, d))

    def test_curve_shape_keys_animate(self):
        obj = self.strip()
        rest = rest_positions(obj)
        d, curve = self.add(obj, points=3)
        bound = world_points(curve.matrix_world, curve_points(curve))
        plane = rigid_frame(curve.matrix_world)
        curve.shape_key_add(name="Basis", from_mix=False)
        key = curve.shape_key_add(name="Up", from_mix=False)
        key.data[2].co = (key.data[2].co[0], 1.5, 0.0)
        key.value = 0.0
        key.keyframe_insert("value", frame=1)
        key.value = 1.0
        key.keyframe_insert("value", frame=9)
        polyline = core("polyline")
        for frame in (1, 5, 9):
            self.scene.frame_set(frame)
            local = curve_points(curve)
            local[2, 1] = 1.5 * key.value
            inv = np.linalg.inv(plane)
            now = world_points(inv, world_points(curve.matrix_world, local))
            q = world_points(inv @ np.array(obj.matrix_world), rest)
            q[:, :2] = polyline.deform(polyline.bind(q[:, :2], world_points(inv, bound)[:, :2]),
                                       now[:, :2])
            expected = world_points(np.linalg.inv(np.array(obj.matrix_world)) @ plane, q)
            self.assertClose(evaluated_positions(obj), expected, msg=f"frame {frame}")
        self.assertNotClose(evaluated_positions(obj), rest)

    def test_scaled_object_rigid_motion_and_edges_in_world(self):
        """On a rotated, non-uniformly scaled object, rotating the polyline rigidly in its
        plane moves the mesh rigidly in the world (techniques §3: rigid-motion covariance)."""
        obj = self.strip()
        obj.scale = (1.0, 3.0, 1.0)
        obj.rotation_euler = (0.3, 0.0, 0.4)
        bpy.context.view_layer.update()
        rest_world = world_points(obj.matrix_world, rest_positions(obj))
        d, curve = self.add(obj, points=4)
        bpy.context.view_layer.update()
        normal = np.array(rigid_frame(curve.matrix_world))[:3, 2]
        centre = np.array(curve.matrix_world)[:3, 3]
        angle = 0.7
        # Rotate every polyline point about the plane's normal through its centre.
        from mathutils import Matrix, Vector
        rot = np.array(Matrix.Rotation(angle, 4, Vector(normal)))[:3, :3]
        inv = np.linalg.inv(np.array(curve.matrix_world))
        for p in curve.data.splines[0].points:
            w = world_points(curve.matrix_world, np.array([p.co[:3]]))[0]
            moved = rot @ (w - centre) + centre
            p.co = (*world_points(inv, np.array([moved]))[0], 1.0)
        settle()
        got = world_points(obj.matrix_world, evaluated_positions(obj))
        expected = (rest_world - centre) @ rot.T + centre
        self.assertClose(got, expected, atol=2e-4)

    def test_rebinding_follows_curve_switch_topology_and_duplicate(self):
        obj = self.strip()
        d, curve = self.add(obj, points=4)
        self.assertEqual(d.polyline_curve, curve.name)
        other = curve.copy()
        other.data = curve.data.copy()
        self.scene.collection.objects.link(other)
        other.location.y += 0.3
        bpy.context.view_layer.update()
        d.curve_object = other                  # picking a curve binds to it
        self.assertEqual(d.polyline_curve, other.name)
        settle()
        self.assertIsNone(live().status(obj, d))
        self.assertClose(evaluated_positions(obj), rest_positions(obj), atol=1e-5)
        # Topology change: no rebind needed, the mesh side is rebound by itself.
        bpy.ops.object.mode_set(mode='EDIT')
        bpy.ops.mesh.select_all(action='SELECT')
        bpy.ops.mesh.subdivide()
        bpy.ops.object.mode_set(mode='OBJECT')
        other.data.splines[0].points[3].co.y += 0.5
        settle()
        self.assertIsNone(live().status(obj, d))
        self.assertNotClose(evaluated_positions(obj), rest_positions(obj))
        activate(obj)
        self.assertEqual(bpy.ops.morph.duplicate_deformer(), {'FINISHED'})
        copy = obj.morph.deformers[1]
        self.assertEqual(len(copy.polyline_rest), 4)
        self.assertEqual(tuple(copy.polyline_frame), tuple(d.polyline_frame))

    def test_deleted_curve_and_repeated_points(self):
        obj = self.strip()
        rest = rest_positions(obj)
        d, curve = self.add(obj, points=3)
        activate(curve)
        bpy.ops.object.delete()
        settle()
        self.assertIn("in no scene", live().status(obj, d))
        self.assertClose(evaluated_positions(obj), rest)
        mesh = bpy.data.meshes.new("Dot")
        mesh.from_pydata([(0, 0, 0)], [], [])
        dot = bpy.data.objects.new("Dot", mesh)
        self.scene.collection.objects.link(dot)
        activate(dot)
        with self.assertRaises(RuntimeError) as caught:
            bpy.ops.morph.add_polyline(source='LINE')
        self.assertIn("repeated points", str(caught.exception))


class TestPolylinePersistence(MorphTestCase):

    def test_save_reopen_and_undo(self):
        obj = add_grid(x=30, y=4, size=2.0, name="Strip")
        activate(obj)
        bpy.ops.ed.undo_push(message="start")
        run_undoable("add_polyline", source='LINE', points=3)
        d = obj.morph.deformers[0]
        curve = d.curve_object
        end = curve.data.splines[0].points[2]
        end.co = (end.co[0], 0.8, 0.0, 1.0)
        settle()
        bent = evaluated_positions(obj)
        self.assertNotClose(bent, rest_positions(obj))
        path = os.path.join(tempfile.mkdtemp(), "polyline.blend")
        bpy.ops.wm.save_as_mainfile(filepath=path)
        bpy.ops.wm.open_mainfile(filepath=path)
        obj = bpy.data.objects["Strip"]
        self.assertClose(evaluated_positions(obj), bent)
        d = obj.morph.deformers[0]
        self.assertEqual(len(d.polyline_rest), 3)
        point = d.curve_object.data.splines[0].points[2]
        point.co = (point.co[0], -0.8, 0.0, 1.0)      # still live after reopening
        settle()
        self.assertNotClose(evaluated_positions(obj), bent)
        bpy.ops.ed.undo_push(message="reopened")
        activate(obj)
        run_undoable("remove_deformer")
        self.assertEqual(len(bpy.data.objects["Strip"].morph.deformers), 0)
        bpy.ops.ed.undo()
        obj = bpy.data.objects["Strip"]
        self.assertEqual(len(obj.morph.deformers), 1)
        self.assertEqual(len(obj.morph.deformers[0].polyline_rest), 3)


class TestGridResolution(MorphTestCase):

    def test_resolution_changed_by_hand_keeps_the_grid(self):
        obj = add_grid(x=10, y=10, size=2.0)
        activate(obj)
        self.assertEqual(bpy.ops.morph.add_grid2d(cells=(2, 2)), {'FINISHED'})
        d = obj.morph.deformers[0]
        grid = d.grid_object
        self.assertEqual(grid.parent, obj, "the grid follows its object")
        before = world_points(grid.matrix_world, grid_points(grid, "co").reshape(-1, 3))
        grid.data.points_u = 5
        bpy.context.view_layer.update()
        after = world_points(grid.matrix_world, grid_points(grid, "co").reshape(-1, 3))
        self.assertClose(after.min(0), before.min(0), atol=1e-6)
        self.assertClose(after.max(0), before.max(0), atol=1e-6)
        settle()
        self.assertClose(evaluated_positions(obj), rest_positions(obj), atol=1e-5)



class TestPlaneFarFromTheMesh(MorphTestCase):
    """Plane coordinates go back to the object in float64 (``kinds.planar``, used by the
    2D grid and the polyline): with a plane whose origin is far from the mesh (a curve
    object's origin far from its points), an identity deformation in the plane leaves the
    mesh where it was, to float32 rounding of the mesh's own coordinates, not of its
    distance to the plane's origin."""

    def test_identity_in_a_far_plane(self):
        base = addon_module("operators.kinds.base")
        rng = np.random.default_rng(3)
        co = rng.uniform(-1.0, 1.0, (5000, 3)).astype(np.float32)

        class Context:
            world = np.identity(4)
            cache = None

        for distance in (10.0, 1000.0):
            plane = np.identity(4)
            c, s = math.cos(0.3), math.sin(0.3)
            plane[:2, :2] = ((c, -s), (s, c))
            plane[:3, 3] = (distance, -0.4 * distance, 0.0)
            out = base.planar(co, Context(), plane, lambda xy: np.array(xy))
            self.assertEqual(out.dtype, np.float32)
            # two float32 steps at 1.0 (rounding at the plane's coordinates would be
            # distance / 1.0 times more)
            self.assertLessEqual(float(np.max(np.abs(out - co))),
                                 2 * float(np.spacing(np.float32(1.0))), f"{distance}")

if __name__ == "__main__":
    unittest.main()
