# SPDX-License-Identifier: GPL-3.0-or-later
"""Scripts see what they ask for (issue 16): ``frame_set`` on a scene that is not the
window's evaluates that scene's Morph stacks at that scene's frame."""

import bpy
import numpy as np

from tests.blender.support import MorphTestCase, activate, add_cylinder, add_deformer, core


class TestOtherScene(MorphTestCase):

    def test_frame_set_on_a_second_scene(self):
        main = bpy.context.window.scene if bpy.context.window else bpy.context.scene
        other = bpy.data.scenes.new("Other")
        self.addCleanup(bpy.data.scenes.remove, other)
        obj = add_cylinder(vertices=12, depth=2.0, name="InOther")
        for coll in list(obj.users_collection):
            coll.objects.unlink(obj)
        other.collection.objects.link(obj)
        rest = np.array([v.co[:] for v in obj.data.vertices])
        with bpy.context.temp_override(scene=other, view_layer=other.view_layers[0],
                                       active_object=obj, object=obj):
            activate_in = other.view_layers[0]
            activate_in.objects.active = obj
            d = add_deformer('TWIST', twist_factor=0.0)
            obj.keyframe_insert(d.path_from_id("twist_factor"), frame=1)
            d.twist_factor = 2.0
            obj.keyframe_insert(d.path_from_id("twist_factor"), frame=11)
        for fc in obj.animation_data.action.fcurves if hasattr(
                obj.animation_data.action, "fcurves") else ():
            for point in fc.keyframe_points:
                point.interpolation = 'LINEAR'
        self.assertEqual(bpy.context.scene, main)
        twist = core("global_deform").twist
        linear = hasattr(obj.animation_data.action, "fcurves")
        for frame, k in ((6, 1.0), (11, 2.0)) + (((3, 0.4),) if linear else ()):
            graph = other.view_layers[0].depsgraph
            bpy.context.evaluated_depsgraph_get()     # the window scene's graph is the active one
            other.frame_set(frame)
            graph.update()
            mesh = obj.evaluated_get(graph).data
            co = np.empty(len(mesh.vertices) * 3, np.float32)
            mesh.vertices.foreach_get("co", co)
            self.assertClose(co.reshape(-1, 3), twist(rest, k), atol=1e-4,
                             msg=f"frame {frame} of the second scene")
