# SPDX-License-Identifier: GPL-3.0-or-later
"""The one-file rule (issue 13): a kind registered from one module of the tests works
like a built-in one: added from the menu's operator, keyframable, evaluated, drawn."""

import bpy
import numpy as np

from tests.blender.support import (
    MorphTestCase, activate, add_cylinder, addon_module, evaluated_positions, rest_positions,
    settle,
)
from tests.blender.test_ui import FakeContext, draw_panel
from tests.blender import kind_shift


class TestOneFilePerKind(MorphTestCase):

    def setUp(self):
        super().setUp()
        self.kinds = addon_module("operators.kinds")
        self.kinds.register_kind(kind_shift.KIND)
        self.addCleanup(self.kinds.unregister_kind, kind_shift.KIND.id)

    def test_a_kind_from_one_module(self):
        obj = add_cylinder(vertices=8, depth=2.0)
        activate(obj)
        rest = rest_positions(obj)
        self.assertEqual(bpy.ops.morph.add_deformer(kind='TEST_SHIFT'), {'FINISHED'})
        d = obj.morph.active
        self.assertEqual(d.kind, 'TEST_SHIFT')
        self.assertEqual(d.name, "Shift (test)")
        d.test_shift_offset = (0.0, 0.0, 0.5)
        settle()
        self.assertClose(evaluated_positions(obj), rest + (0.0, 0.0, 0.5))
        # keyframable like any parameter
        obj.keyframe_insert(d.path_from_id("test_shift_offset"), frame=1)
        d.test_shift_offset = (1.0, 0.0, 0.0)
        obj.keyframe_insert(d.path_from_id("test_shift_offset"), frame=5)
        bpy.context.scene.frame_set(1)
        self.assertClose(evaluated_positions(obj), rest + (0.0, 0.0, 0.5))
        bpy.context.scene.frame_set(5)
        self.assertClose(evaluated_positions(obj), rest + (1.0, 0.0, 0.0))
        # the sidebar draws it through the registry
        sidebar = addon_module("panels.sidebar")
        log = draw_panel(sidebar.MORPH_PT_deformer, FakeContext(obj))
        self.assertIn(("prop", "test_shift_offset"), log)
        menus_log = draw_panel(addon_module("operators.stack_ops").MORPH_MT_add_deformer,
                               FakeContext(obj))
        plain = [k for k in self.kinds.KINDS.values() if not k.add_operator]
        self.assertIn(kind_shift.KIND, plain)
        self.assertEqual(menus_log.count(("operator", "morph.add_deformer")), len(plain))
        self.assertIn('TEST_SHIFT', [item[0] for item in self.kinds.enum_items()])
        bpy.ops.morph.remove_deformer()
        settle()
        self.assertClose(evaluated_positions(obj), rest)
