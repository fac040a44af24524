# SPDX-License-Identifier: GPL-3.0-or-later
"""Lattices for a selection and control objects on removal (issue 16); files that travel."""

import os
import tempfile

import bpy
import numpy as np

from tests.blender.support import (
    MorphTestCase, activate, add_cylinder, add_deformer, addon_module, evaluated_positions,
    settle,
)


def world_corners(obj):
    m = np.array(obj.matrix_world)
    pts = np.array([v.co[:] for v in obj.data.vertices])
    return pts @ m[:3, :3].T + m[:3, 3]


class TestAddFFDForASelection(MorphTestCase):

    def test_one_lattice_around_all_selected_meshes(self):
        a = add_cylinder(vertices=8, depth=2.0, location=(0, 0, 0), name="A")
        b = add_cylinder(vertices=8, depth=2.0, location=(5, 1, 0), name="B")
        bpy.ops.object.select_all(action='DESELECT')
        a.select_set(True)
        b.select_set(True)
        bpy.context.view_layer.objects.active = a
        self.assertEqual(bpy.ops.morph.add_ffd(resolution=(3, 3, 3)), {'FINISHED'})
        da, db = a.morph.active, b.morph.active
        self.assertEqual((da.kind, db.kind), ('FFD', 'FFD'))
        self.assertIs(da.lattice_object, db.lattice_object)
        lat = da.lattice_object
        m = np.array(lat.matrix_world)
        inv = np.linalg.inv(m)
        for obj in (a, b):
            local = world_corners(obj) @ inv[:3, :3].T + inv[:3, 3]
            self.assertTrue(np.all(np.abs(local) <= 0.5 + 1e-6), obj.name)
        # Moving a control point moves both meshes.
        before = {o.name: evaluated_positions(o) for o in (a, b)}
        for p in lat.data.points:
            p.co_deform.z += 0.5
        settle()
        for obj in (a, b):     # every control point up by 0.5: a translation of both
            shift = m[:3, :3] @ np.array([0.0, 0.0, 0.5])      # lattice space -> world
            self.assertClose(evaluated_positions(obj), before[obj.name] + shift,
                             atol=1e-4, msg=obj.name)


class TestRemoveControlObject(MorphTestCase):

    def test_remove_offers_the_lattice_morph_made(self):
        obj = add_cylinder(vertices=8, depth=2.0)
        activate(obj)
        self.assertEqual(bpy.ops.morph.add_ffd(), {'FINISHED'})
        lat = obj.morph.active.lattice_object
        name = lat.name
        stack_ops = addon_module("operators.stack_ops")
        self.assertEqual(stack_ops.removable_controls(obj, obj.morph.active), [lat])
        self.assertEqual(bpy.ops.morph.remove_deformer(remove_control=True), {'FINISHED'})
        self.assertNotIn(name, bpy.data.objects)

    def test_default_keeps_it_and_a_used_or_foreign_one_stays(self):
        obj = add_cylinder(vertices=8, depth=2.0)
        activate(obj)
        self.assertEqual(bpy.ops.morph.add_ffd(), {'FINISHED'})
        lat = obj.morph.active.lattice_object
        self.assertEqual(bpy.ops.morph.remove_deformer(), {'FINISHED'})
        self.assertIn(lat.name, bpy.data.objects)            # scripts: kept by default
        # A lattice two deformers use is not removed with one of them.
        d1 = add_deformer('FFD', lattice_object=lat)
        add_deformer('FFD', lattice_object=lat)
        obj.morph.active_index = 0
        self.assertEqual(bpy.ops.morph.remove_deformer(remove_control=True), {'FINISHED'})
        self.assertIn(lat.name, bpy.data.objects)
        self.assertIsNotNone(d1)
        # A lattice the user made is never removed.
        bpy.ops.object.add(type='LATTICE')
        mine = bpy.context.object
        activate(obj)
        obj.morph.active.lattice_object = mine
        self.assertEqual(bpy.ops.morph.remove_deformer(remove_control=True), {'FINISHED'})
        self.assertIn(mine.name, bpy.data.objects)


class TestFilesThatTravel(MorphTestCase):

    def test_saving_an_animated_unbaked_stack_tells_once(self):
        handlers = addon_module("operators.handlers")
        obj = add_cylinder(vertices=8, depth=2.0, name="Animated")
        activate(obj)
        d = add_deformer('TWIST', twist_factor=0.0)
        obj.keyframe_insert(d.path_from_id("twist_factor"), frame=1)
        d.twist_factor = 1.0
        obj.keyframe_insert(d.path_from_id("twist_factor"), frame=10)
        still = add_cylinder(vertices=8, depth=2.0, location=(4, 0, 0), name="Still")
        activate(still)
        add_deformer('TWIST', twist_factor=0.5)
        path = os.path.join(tempfile.mkdtemp(), "travel.blend")
        handlers._told.discard(path)
        from tests.blender.test_trust import captured_output
        with captured_output() as cap:
            bpy.ops.wm.save_as_mainfile(filepath=path)
        self.assertEqual(cap.text.count("render machine") + cap.text.count("renders this file"),
                         1, cap.text[-2000:])
        self.assertIn("'Animated'", cap.text)
        self.assertNotIn("'Still'", cap.text)
        self.assertIn("Animated", handlers.travel_notice)
        with captured_output() as cap:
            bpy.ops.wm.save_as_mainfile(filepath=path)
        self.assertNotIn("renders this file", cap.text, "told once per file")
        # Baked: nothing to say.
        activate(obj)
        self.assertEqual(bpy.ops.morph.bake_for_export(frame_start=1, frame_end=3),
                         {'FINISHED'})
        self.assertTrue(obj.morph.baked)
        self.assertEqual(handlers.unbaked_animated([obj, still]), [])
