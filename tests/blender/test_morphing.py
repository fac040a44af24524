# SPDX-License-Identifier: GPL-3.0-or-later
"""Morph Objects (techniques §6) and Capture as Shape Key (techniques §0) in Blender: shape keys on a
common topology, driven by a keyframable morph factor that plays without the add-on."""

import os
import tempfile
import unittest

import bpy
import numpy as np

from tests.blender.support import (
    ADDON_MODULE, MorphTestCase, activate, add_cylinder, add_deformer, addon_module, core,
    ensure_enabled, evaluated_positions, rest_positions,
)


def select(objects, active):
    for o in bpy.context.view_layer.objects:
        o.select_set(o in objects)
    bpy.context.view_layer.objects.active = active


def mesh_object(name, vertices, faces, location=(0.0, 0.0, 0.0), scale=1.0):
    mesh = bpy.data.meshes.new(name)
    mesh.from_pydata((np.asarray(vertices) * scale).tolist(), [], np.asarray(faces).tolist())
    mesh.validate()
    obj = bpy.data.objects.new(name, mesh)
    obj.location = location
    bpy.context.scene.collection.objects.link(obj)
    bpy.context.view_layer.update()
    return obj


def key_points(obj, name):
    kb = obj.data.shape_keys.key_blocks[name]
    co = np.empty(len(kb.points) * 3, np.float32)
    kb.points.foreach_get("co", co)
    return co.reshape(-1, 3).astype(np.float64)


def fake_operator(report, **props):
    """Morph Objects' steps bound to a plain namespace (the operator's own methods), with
    its properties' defaults overridden by ``props`` and reports collected in ``report``."""
    import types
    cls = bpy.types.MORPH_OT_morph_objects
    values = dict(method='AUTO', subdivisions=4, slices=32, rays=64, mapping='AUTO',
                  use_features=True, topology='AUTO', size=0, animate=True)
    values.update(props)
    op = types.SimpleNamespace(report=lambda kind, message: report.append((kind, message)),
                               **values)
    for name in ("_start", "_step", "_pair_step", "_sphere_step", "_sphere_total",
                 "_check_memory", "_names", "_fail", "_add_target", "_abort", "_finish",
                 "_options", "_features", "_build", "execute"):
        setattr(op, name, types.MethodType(getattr(cls, name), op))
    for name in ("step_errors", "failure_prefix", "cancel_message", "steps_per_tick"):
        setattr(op, name, getattr(cls, name))
    op._end_modal = lambda context: None
    return op


def run_fake(op):
    return op.execute(bpy.context)


class TestMorphObjects(MorphTestCase):

    def test_star_shaped_morph_with_keyframed_factor(self):
        sampling = core("morphing").sampling
        bpy.ops.mesh.primitive_uv_sphere_add(segments=32, ring_count=16, radius=1.0)
        sphere = bpy.context.object
        bpy.ops.mesh.primitive_cube_add(size=1.6, location=(0.2, 0.1, 0.0))
        cube = bpy.context.object
        bpy.ops.object.modifier_add(type='BEVEL')
        cube.modifiers[-1].segments = 3
        cube.modifiers[-1].width = 0.2
        select([sphere, cube], sphere)
        self.assertEqual(bpy.ops.morph.morph_objects(method='STAR', subdivisions=4), {'FINISHED'})
        obj = bpy.context.object
        self.assertEqual([kb.name for kb in obj.data.shape_keys.key_blocks], ["Sphere", "Cube"])
        a, b = key_points(obj, "Sphere"), key_points(obj, "Cube")
        faces = np.array([p.vertices[:] for p in obj.data.polygons])
        # Endpoints reproduce their objects (1% of the bounding-box diagonal).
        from tests.blender.test_morphing import world_mesh
        for points, source in ((a, sphere), (b, cube)):
            vs, fs = world_mesh(source)
            diag = np.linalg.norm(vs.max(0) - vs.min(0))
            self.assertLess(sampling.surface_distance(points, faces, vs, fs) / diag, 0.01)
        scene = self.scene
        for frame in (scene.frame_start, (scene.frame_start + scene.frame_end) // 2, scene.frame_end):
            scene.frame_set(frame)
            f = obj["morph_factor"]
            self.assertClose(evaluated_positions(obj), (1 - f) * a + f * b, atol=1e-5,
                             msg=f"frame {frame}")
        self.assertAlmostEqual(obj["morph_factor"], 1.0)
        # Saved and opened without the add-on: the drivers still play the morph.
        path = os.path.join(tempfile.mkdtemp(), "morph.blend")
        name = obj.name
        middle = (scene.frame_start + scene.frame_end) // 2
        bpy.ops.wm.save_as_mainfile(filepath=path)
        bpy.ops.preferences.addon_disable(module=ADDON_MODULE)
        try:
            bpy.ops.wm.open_mainfile(filepath=path)
            obj = bpy.data.objects[name]
            bpy.context.scene.frame_set(middle)
            f = obj["morph_factor"]
            self.assertGreater(f, 0.1)
            self.assertLess(f, 0.9)
            self.assertClose(evaluated_positions(obj), (1 - f) * a + f * b, atol=1e-5)
        finally:
            ensure_enabled()

    def test_same_topology_sequence_of_three(self):
        base = add_cylinder(vertices=12, name="A")
        objects = [base]
        for i, scale in enumerate((1.5, 0.5), start=1):
            other = base.copy()
            other.data = base.data.copy()
            other.name = "ABC"[i]
            self.scene.collection.objects.link(other)
            for v in other.data.vertices:
                v.co.z *= scale
            objects.append(other)
        select(objects, base)
        self.assertEqual(bpy.ops.morph.morph_objects(method='SAME', animate=False), {'FINISHED'})
        obj = bpy.context.object
        self.assertEqual([kb.name for kb in obj.data.shape_keys.key_blocks], ["A", "B", "C"])
        pts = [key_points(obj, n) for n in "ABC"]
        for f, expected in ((0.0, pts[0]), (1.0, pts[1]), (1.5, (pts[1] + pts[2]) / 2),
                            (2.0, pts[2])):
            obj["morph_factor"] = f
            obj.update_tag()
            self.assertClose(evaluated_positions(obj), expected, atol=1e-5, msg=str(f))

    def test_sphere_mapping_of_a_non_star_shaped_object(self):
        from tests.core import nonstar_meshes
        sampling = core("morphing").sampling
        u = mesh_object("U", *nonstar_meshes.u_block(), location=(0.0, 0.0, 0.0), scale=0.2)
        bpy.ops.mesh.primitive_uv_sphere_add(segments=24, ring_count=12, radius=1.0,
                                             location=(1.0, 0.0, 0.5))
        ball = bpy.context.object
        # A feature pair: the U's highest vertex and the ball's lowest.
        va, _ = world_mesh(u)
        vb, _ = world_mesh(ball)
        ia, ib = int(np.argmax(va[:, 2])), int(np.argmin(vb[:, 2]))
        u.vertex_groups.new(name="Feature tip").add([ia], 1.0, 'REPLACE')
        ball.vertex_groups.new(name="Feature tip").add([ib], 1.0, 'REPLACE')
        select([u, ball], u)
        with self.assertRaises(RuntimeError) as caught:
            bpy.ops.morph.morph_objects(method='STAR')
        self.assertIn("star", str(caught.exception).lower())
        self.assertEqual(bpy.ops.morph.morph_objects(method='SPHERE'), {'FINISHED'})
        obj = bpy.context.object
        self.assertEqual([kb.name for kb in obj.data.shape_keys.key_blocks], ["U", "Sphere"])
        a, b = key_points(obj, "U"), key_points(obj, "Sphere")
        faces = np.array([p.vertices[:] for p in obj.data.polygons])
        for points, source in ((a, u), (b, ball)):
            vs, fs = world_mesh(source)
            diag = np.linalg.norm(vs.max(0) - vs.min(0))
            self.assertLess(sampling.surface_distance(points, faces, vs, fs) / diag, 0.01)
        np.testing.assert_allclose(a[ia], va[ia], atol=1e-5)
        np.testing.assert_allclose(b[ia], vb[ib], atol=1e-5, err_msg="the feature pair meets")
        scene = self.scene
        scene.frame_set((scene.frame_start + scene.frame_end) // 2)
        f = obj["morph_factor"]
        self.assertGreater(f, 0.1)
        self.assertClose(evaluated_positions(obj), (1 - f) * a + f * b, atol=1e-5)

    def test_sphere_mapping_refuses_a_torus_naming_it(self):
        bpy.ops.mesh.primitive_torus_add()
        torus = bpy.context.object
        bpy.ops.mesh.primitive_uv_sphere_add(location=(3, 0, 0))
        sphere = bpy.context.object
        select([torus, sphere], torus)
        with self.assertRaises(RuntimeError) as caught:
            bpy.ops.morph.morph_objects(method='SPHERE')
        text = str(caught.exception)
        self.assertIn("genus", text)
        self.assertIn(f"'{torus.name}'", text)
        self.assertNotIn("sphere_map", text)
        self.assertNotIn("mesh A", text)
        self.assertEqual(len(bpy.data.objects), 2)

    def test_sphere_mapping_sequence_of_three(self):
        """Three objects on one resampled common mesh; the keyframed factor reaches each."""
        from tests.core import nonstar_meshes
        sampling = core("morphing").sampling
        u = mesh_object("U", *nonstar_meshes.u_block(), scale=0.2)
        bpy.ops.mesh.primitive_uv_sphere_add(segments=24, ring_count=12, radius=1.0,
                                             location=(2.0, 0.0, 0.5))
        ball = bpy.context.object
        ball.name = "V Ball"
        bpy.ops.mesh.primitive_cube_add(size=1.5, location=(4.0, 0.0, 0.0))
        cube = bpy.context.object
        cube.name = "W Cube"
        select([u, ball, cube], u)
        report = []
        op = fake_operator(report, method='SPHERE')
        self.assertEqual(run_fake(op), {'FINISHED'})
        obj = bpy.context.object
        names = [kb.name for kb in obj.data.shape_keys.key_blocks]
        self.assertEqual(names, ["U", "V Ball", "W Cube"])
        faces = np.array([p.vertices[:] for p in obj.data.polygons])
        keys = [key_points(obj, n) for n in names]
        for points, source in zip(keys, (u, ball, cube)):
            vs, fs = world_mesh(source)
            diag = np.linalg.norm(vs.max(0) - vs.min(0))
            self.assertLess(sampling.surface_distance(points, faces, vs, fs) / diag, 0.01,
                            source.name)
        info = [m for kind, m in report if kind == {'INFO'}]
        self.assertTrue(any("resampled mesh of" in m and f"{len(faces):,} triangles" in m
                            for m in info), report)
        # the keyframed factor runs from the first (0) to the last (2) through the second
        scene = self.scene
        scene.frame_set(scene.frame_start)
        self.assertAlmostEqual(obj["morph_factor"], 0.0)
        self.assertClose(evaluated_positions(obj), keys[0], atol=1e-5)
        scene.frame_set(scene.frame_end)
        self.assertAlmostEqual(obj["morph_factor"], 2.0)
        self.assertClose(evaluated_positions(obj), keys[2], atol=1e-5)
        seen = {}
        for frame in range(scene.frame_start, scene.frame_end + 1):
            scene.frame_set(frame)
            seen[frame] = obj["morph_factor"]
        frame = min(seen, key=lambda k: abs(seen[k] - 1.0))
        self.assertLessEqual(abs(seen[frame] - 1.0),
                             2.0 / (scene.frame_end - scene.frame_start) + 1e-6)
        scene.frame_set(frame)
        f = seen[frame]
        blend = ((1 - f) * keys[0] + f * keys[1] if f <= 1
                 else (2 - f) * keys[1] + (f - 1) * keys[2])
        self.assertClose(evaluated_positions(obj), blend, atol=1e-5, msg=f"frame {frame}")
        obj.animation_data_clear()
        for f, expected in ((1.0, keys[1]), (1.5, (keys[1] + keys[2]) / 2)):
            obj["morph_factor"] = f
            obj.update_tag()
            self.assertClose(evaluated_positions(obj), expected, atol=1e-5, msg=str(f))

    def test_auto_takes_sphere_mapping_for_a_sequence(self):
        from tests.core import nonstar_meshes
        # A helix: no kernel point sees it all and its slices cut it in separate outlines,
        # so neither star-shaped nor axial sampling takes the sequence.
        u = mesh_object("U", *nonstar_meshes.helix(rings=60), scale=0.5)
        bpy.ops.mesh.primitive_uv_sphere_add(segments=16, ring_count=8, location=(3, 0, 0))
        sphere = bpy.context.object
        bpy.ops.mesh.primitive_cube_add(location=(6, 0, 0))
        cube = bpy.context.object
        select([u, sphere, cube], u)
        report = []
        op = fake_operator(report, method='AUTO', slices=8, rays=8)
        self.assertEqual(run_fake(op), {'FINISHED'})
        obj = bpy.context.object
        self.assertEqual(len(obj.data.shape_keys.key_blocks), 3)
        self.assertTrue(any("Sphere Mapping" in m for _, m in report), report)

    def test_resampled_common_mesh_through_the_operator(self):
        sampling = core("morphing").sampling
        bpy.ops.mesh.primitive_uv_sphere_add(segments=48, ring_count=24, radius=1.0)
        ball = bpy.context.object
        bpy.ops.mesh.primitive_cube_add(size=1.6, location=(0.3, 0.0, 0.0))
        cube = bpy.context.object
        bpy.ops.object.modifier_add(type='SUBSURF')
        cube.modifiers[-1].levels = 3
        select([ball, cube], ball)
        sizes = []
        for topology, size in (('RESAMPLED', 0), ('EXACT', 0), ('RESAMPLED', 3000)):
            report = []
            op = fake_operator(report, method='SPHERE', topology=topology, size=size)
            self.assertEqual(run_fake(op), {'FINISHED'})
            obj = bpy.context.object
            faces = np.array([p.vertices[:] for p in obj.data.polygons])
            info = " ".join(m for _, m in report)
            which = "exact overlay" if topology == 'EXACT' else "resampled mesh"
            self.assertIn(f"{which} of {len(faces):,} triangles", info)
            for name, source in ((ball.name, ball), (cube.name, cube)):
                vs, fs = world_mesh(source)
                diag = np.linalg.norm(vs.max(0) - vs.min(0))
                self.assertLess(sampling.surface_distance(key_points(obj, name), faces, vs, fs)
                                / diag, 0.01, f"{topology} {name}")
            sizes.append(len(faces))
            bpy.data.objects.remove(obj)
            select([ball, cube], ball)
        larger = max(len(world_mesh(o)[1]) for o in (ball, cube))
        self.assertLessEqual(sizes[0], 2 * larger)
        self.assertGreater(sizes[1], sizes[0])
        self.assertLessEqual(sizes[2], 3000)

    def test_memory_budget_refuses_with_the_size(self):
        ops = addon_module("operators.morph_ops")
        bpy.ops.mesh.primitive_uv_sphere_add(segments=24, ring_count=12)
        ball = bpy.context.object
        bpy.ops.mesh.primitive_cube_add(size=1.5)
        cube = bpy.context.object
        select([ball, cube], ball)
        before = (len(bpy.data.objects), len(bpy.data.meshes))
        saved = ops.MEMORY_BUDGET
        ops.MEMORY_BUDGET = 1000
        try:
            for topology in ('EXACT', 'RESAMPLED'):
                with self.assertRaises(RuntimeError) as caught:
                    bpy.ops.morph.morph_objects(method='SPHERE', topology=topology)
                text = str(caught.exception)
                self.assertRegex(text, r"about [\d,]+ triangles")
                self.assertIn("GB", text)
                self.assertIn(f"'{ball.name}'", text)
                self.assertEqual((len(bpy.data.objects), len(bpy.data.meshes)), before)
        finally:
            ops.MEMORY_BUDGET = saved

    def test_out_of_memory_is_a_report(self):
        ops = addon_module("operators.morph_ops")
        bpy.ops.mesh.primitive_uv_sphere_add(segments=16, ring_count=8)
        ball = bpy.context.object
        bpy.ops.mesh.primitive_cube_add(size=1.5)
        cube = bpy.context.object
        select([ball, cube], ball)
        before = (len(bpy.data.objects), len(bpy.data.meshes))
        saved = ops.morphing.sphere_morphing.sequence_stages

        def exhausted(*args, **kwargs):
            yield "map 1"
            raise MemoryError()
        ops.morphing.sphere_morphing.sequence_stages = exhausted
        try:
            with self.assertRaises(RuntimeError) as caught:
                bpy.ops.morph.morph_objects(method='SPHERE')
        finally:
            ops.morphing.sphere_morphing.sequence_stages = saved
        self.assertIn("Out of memory", str(caught.exception))
        self.assertNotIn("Traceback", str(caught.exception))
        self.assertEqual((len(bpy.data.objects), len(bpy.data.meshes)), before)

    def test_messages_name_the_objects(self):
        base = add_cylinder(vertices=12, name="Tall")
        other = add_cylinder(vertices=10, name="Short")
        select([base, other], base)
        with self.assertRaises(RuntimeError) as caught:
            bpy.ops.morph.morph_objects(method='SAME')
        text = str(caught.exception)
        self.assertIn("'Tall'", text)
        self.assertIn("'Short'", text)
        self.assertIn("topologies differ", text)
        self.assertNotIn("correspond", text)

    def test_escape_cancels_and_leaves_nothing(self):
        import types
        bpy.ops.mesh.primitive_uv_sphere_add(segments=16, ring_count=8)
        a = bpy.context.object
        bpy.ops.mesh.primitive_cube_add(size=1.5)
        b = bpy.context.object
        bpy.ops.mesh.primitive_ico_sphere_add(subdivisions=2, location=(0.1, 0.0, 0.0))
        c = bpy.context.object
        select([a, b, c], a)
        before = (len(bpy.data.objects), len(bpy.data.meshes))
        cls = bpy.types.MORPH_OT_morph_objects
        op = fake_operator([], method='STAR', subdivisions=2)
        self.assertTrue(op._start(bpy.context))
        self.assertFalse(op._step(bpy.context), "two objects to go: not done after one")
        event = types.SimpleNamespace(type='ESC', value='PRESS')
        self.assertEqual(cls.modal(op, bpy.context, event), {'CANCELLED'})
        self.assertEqual((len(bpy.data.objects), len(bpy.data.meshes)), before)
        # The same steps to the end make the object (the modal run's timer path).
        self.assertTrue(op._start(bpy.context))
        timer = types.SimpleNamespace(type='TIMER', value='NOTHING')
        result = {'RUNNING_MODAL'}
        while result == {'RUNNING_MODAL'}:
            result = cls.modal(op, bpy.context, timer)
        self.assertEqual(result, {'FINISHED'})
        self.assertEqual(len(bpy.data.objects), before[0] + 1)
        obj = bpy.context.object
        self.assertEqual(len(obj.data.shape_keys.key_blocks), 3)
        # Sphere mapping runs in stages (map each object, align, common mesh): Esc between.
        mesh = obj.data
        bpy.data.objects.remove(obj)
        bpy.data.meshes.remove(mesh)
        for objects, topology in (([a, b], 'EXACT'), ([a, b, c], 'AUTO')):
            select(objects, a)
            op.method = 'SPHERE'
            op.topology = topology
            self.assertTrue(op._start(bpy.context))
            self.assertFalse(op._step(bpy.context), "after mapping the first")
            self.assertFalse(op._step(bpy.context), "after mapping the second")
            self.assertEqual(cls.modal(op, bpy.context, event), {'CANCELLED'})
            self.assertEqual((len(bpy.data.objects), len(bpy.data.meshes)), before)
            self.assertTrue(op._start(bpy.context))
            steps = 1
            while not op._step(bpy.context):
                steps += 1
            self.assertGreaterEqual(steps, len(objects) + 2)
            self.assertEqual(op._finish(bpy.context), {'FINISHED'})
            obj = bpy.context.object
            self.assertEqual([kb.name for kb in obj.data.shape_keys.key_blocks],
                             [o.name for o in objects])
            mesh = obj.data
            bpy.data.objects.remove(obj)
            bpy.data.meshes.remove(mesh)

    def test_refusals_are_messages(self):
        bpy.ops.mesh.primitive_torus_add()
        torus = bpy.context.object
        bpy.ops.mesh.primitive_uv_sphere_add()
        sphere = bpy.context.object
        select([torus, sphere], torus)
        with self.assertRaises(RuntimeError) as caught:
            bpy.ops.morph.morph_objects(method='STAR')
        self.assertIn("star", str(caught.exception).lower())
        select([sphere], sphere)
        self.assertFalse(bpy.ops.morph.morph_objects.poll())


class TestInBetweens(MorphTestCase):

    def test_in_between_targets_on_one_slider(self):
        obj = add_cylinder(vertices=8)
        obj.shape_key_add(name="Basis", from_mix=False)
        rest = rest_positions(obj)
        shapes = []
        for name, scale in (("Quarter", 1.2), ("Half", 1.5), ("Full", 2.0)):
            kb = obj.shape_key_add(name=name, from_mix=False)
            co = rest.copy()
            co[:, 0] *= scale
            kb.points.foreach_set("co", co.astype(np.float32).ravel())
            shapes.append(co)
        activate(obj)
        self.assertEqual(bpy.ops.morph.in_between_targets(positions="0.25, 0.5, 1.0"),
                         {'FINISHED'})
        a, b, c = shapes
        for f, expected in ((0.0, rest), (0.125, (rest + a) / 2), (0.25, a),
                            (0.375, (a + b) / 2), (0.75, (b + c) / 2), (1.0, c)):
            obj["blend"] = f
            obj.update_tag()
            self.assertClose(evaluated_positions(obj), expected, atol=1e-5, msg=str(f))
        with self.assertRaises(RuntimeError) as caught:
            bpy.ops.morph.in_between_targets(positions="0.5, 0.25, 1")
        self.assertIn("increase", str(caught.exception))


    def test_in_between_targets_never_replaces_a_users_property(self):
        obj = add_cylinder(vertices=8)
        obj.shape_key_add(name="Basis", from_mix=False)
        kb = obj.shape_key_add(name="Wide", from_mix=False)
        co = rest_positions(obj)
        co[:, 0] *= 2.0
        kb.points.foreach_set("co", co.astype(np.float32).ravel())
        obj["blend"] = "my notes"
        activate(obj)
        self.assertEqual(bpy.ops.morph.in_between_targets(), {'FINISHED'})
        self.assertEqual(obj["blend"], "my notes")
        self.assertIn("blend_1", obj.keys())
        obj["blend_1"] = 1.0
        obj.update_tag()
        self.assertClose(evaluated_positions(obj), co, atol=1e-5)
        # run again: its own slider is reused, the user's property still untouched
        self.assertEqual(bpy.ops.morph.in_between_targets(), {'FINISHED'})
        self.assertEqual(obj["blend"], "my notes")
        self.assertNotIn("blend_2", obj.keys())
        # a slider name free of properties is used as given
        self.assertEqual(bpy.ops.morph.in_between_targets(slider="mix"), {'FINISHED'})
        self.assertIn("mix", obj.keys())


class TestCapture(MorphTestCase):

    def test_capture_stack_result_as_shape_key(self):
        gd = core("global_deform")
        obj = add_cylinder()
        rest = rest_positions(obj)
        add_deformer('TWIST', twist_factor=0.8)
        self.assertEqual(bpy.ops.morph.capture_shape_key(), {'FINISHED'})
        name = f"{obj.name} Captured"
        self.assertClose(key_points(obj, name), gd.twist(rest, 0.8))
        obj.morph.enabled = False
        obj.data.shape_keys.key_blocks[name].value = 0.5
        bpy.context.view_layer.update()
        self.assertClose(evaluated_positions(obj), rest + 0.5 * (gd.twist(rest, 0.8) - rest))


def world_mesh(obj):
    depsgraph = bpy.context.evaluated_depsgraph_get()
    mesh = obj.evaluated_get(depsgraph).to_mesh()
    mesh.calc_loop_triangles()
    co = np.array([v.co[:] for v in mesh.vertices])
    tris = np.array([t.vertices[:] for t in mesh.loop_triangles])
    obj.evaluated_get(depsgraph).to_mesh_clear()
    m = np.array(obj.matrix_world)
    return co @ m[:3, :3].T + m[:3, 3], tris


if __name__ == "__main__":
    unittest.main()
