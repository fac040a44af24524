# SPDX-License-Identifier: GPL-3.0-or-later
"""The sidebar panels, list and menus draw every deformer kind without errors, and only
reference properties and operators that exist (background mode has no real UI, so the
layout is a recording stand-in)."""

import unittest

import bpy
import numpy as np

from tests.blender.support import (
    MorphTestCase, activate, add_cylinder, add_deformer, addon_module,
)


class _OperatorProps:
    def __init__(self, idname):
        self.idname = idname

    def __setattr__(self, name, value):
        if name != "idname":
            rna = _operator_rna(self.idname)
            assert name in rna.properties, f"{self.idname} has no property {name!r}"
        object.__setattr__(self, name, value)


def _operator_rna(idname):
    module, name = idname.split(".")
    return getattr(getattr(bpy.ops, module), name).get_rna_type()


class RecordingLayout:
    """Stands in for bpy.types.UILayout and checks what the draw code asks for."""

    def __init__(self, log):
        self.log = log
        self.use_property_split = False
        self.use_property_decorate = False
        self.active = True
        self.enabled = True

    def _sub(self, *_args, **_kwargs):
        return RecordingLayout(self.log)

    row = column = box = split = grid_flow = column_flow = _sub

    def prop(self, data, prop, **_kwargs):
        assert prop in data.bl_rna.properties, f"{data!r} has no property {prop!r}"
        self.log.append(("prop", prop))

    def prop_search(self, data, prop, search_data, search_prop, **_kwargs):
        assert prop in data.bl_rna.properties, f"{data!r} has no property {prop!r}"
        assert search_prop in search_data.bl_rna.properties, search_prop
        self.log.append(("prop_search", prop))

    def operator(self, idname, **_kwargs):
        assert _operator_rna(idname) is not None
        self.log.append(("operator", idname))
        return _OperatorProps(idname)

    def menu(self, idname, **_kwargs):
        assert hasattr(bpy.types, idname), f"no menu {idname}"
        self.log.append(("menu", idname))

    def label(self, **kwargs):
        self.log.append(("label", kwargs.get("text", "")))

    def template_list(self, list_type, _list_id, data, prop, active_data, active_prop, **_kw):
        assert hasattr(bpy.types, list_type), list_type
        assert prop in data.bl_rna.properties and active_prop in active_data.bl_rna.properties
        self.log.append(("template_list", list_type))

    def separator(self, **_kwargs):
        pass


class FakeContext:
    def __init__(self, obj):
        self.object = obj
        self.active_object = obj
        self.mode = 'EDIT_MESH' if obj.mode == 'EDIT' else 'OBJECT'
        self.scene = bpy.context.scene


class Drawer:
    """Stands in for the panel/menu instance that Blender passes as ``self``."""

    def __init__(self, log):
        self.layout = RecordingLayout(log)


def draw_panel(cls, context, header=False):
    log = []
    panel = Drawer(log)
    if header and hasattr(cls, "draw_header"):
        cls.draw_header(panel, context)
    cls.draw(panel, context)
    return log


class TestSidebar(MorphTestCase):

    def test_panels_draw_every_kind(self):
        sidebar = addon_module("panels.sidebar")
        kinds = addon_module("operators.kinds")
        obj = add_cylinder()
        for kind in kinds.KINDS:
            add_deformer(kind)
        stack = obj.morph
        ctx = FakeContext(obj)
        log = draw_panel(sidebar.MORPH_PT_stack, ctx, header=True)
        self.assertIn(("template_list", "MORPH_UL_deformers"), log)
        self.assertIn(("menu", "MORPH_MT_add_deformer"), log)
        for i, d in enumerate(stack.deformers):
            stack.active_index = i
            self.assertTrue(sidebar.MORPH_PT_deformer.poll(ctx))
            log = draw_panel(sidebar.MORPH_PT_deformer, ctx, header=True)
            drawn = {entry[1] for entry in log if entry[0] in ("prop", "prop_search")}
            self.assertIn("strength", drawn)
            kind = kinds.KINDS[d.kind]
            for name in kind.params:
                self.assertIn(name, drawn, f"{d.kind}: parameter {name} is not in the panel")
            draw_panel(sidebar.MORPH_PT_deformer_mask, ctx)
            item_log = []
            sidebar.MORPH_UL_deformers.draw_item(None, None, RecordingLayout(item_log), stack,
                                                 d, 0, stack, "active_index", i)
            self.assertIn(("prop", "show_render"), item_log)
        log = draw_panel(sidebar.MORPH_PT_bake, ctx)
        self.assertIn(("operator", "morph.bake_stack"), log)
        self.assertFalse(sidebar.MORPH_PT_tools.poll(ctx))

    def test_lattice_panel_and_ffd_cage_overlay(self):
        sidebar = addon_module("panels.sidebar")
        overlay = addon_module("panels.overlays")
        lattice = addon_module("operators.lattice")
        obj = add_cylinder()
        self.assertEqual(bpy.ops.morph.add_ffd(resolution=(4, 4, 4)), {'FINISHED'})
        lat = obj.morph.deformers[0].lattice_object
        # The cage: 3 directions x 16 grid lines, each sampled; undeformed = the box grid.
        segments = [(p, c) for _k, _prim, p, c in overlay.geometry(bpy.context, {'FFD'})]
        self.assertEqual(len(segments), 1)
        pairs, _color = segments[0]
        self.assertEqual(pairs.shape, (48 * 15 * 2, 3))
        m = np.array(lat.matrix_world)
        inside = (pairs - m[:3, 3]) @ np.linalg.inv(m[:3, :3]).T
        rest = np.array([p.co[:] for p in lat.data.points])
        self.assertTrue(np.all(inside >= rest.min(0) - 1e-5) and np.all(inside <= rest.max(0) + 1e-5))
        lat.data.points[0].co_deform = (-3.0, -3.0, -3.0)
        bpy.context.view_layer.update()
        moved = [(p, c) for _k, _prim, p, c in overlay.geometry(bpy.context, {'FFD'})][0][0]
        self.assertGreater(float(np.abs(moved - pairs).max()), 0.1)
        self.assertEqual(lattice.cage_lines(np.zeros((2, 3, 4, 3)), samples=5).shape,
                         (3 * 4 + 2 * 4 + 2 * 3, 5, 3))
        activate(lat)
        log = draw_panel(sidebar.MORPH_PT_lattice, FakeContext(lat))
        self.assertIn(("operator", "morph.ffd_join_lattices"), log)
        self.assertIn(("prop", "continuity_order"), log)

    def test_panel_hidden_for_non_mesh(self):
        sidebar = addon_module("panels.sidebar")
        bpy.ops.object.camera_add()
        self.assertFalse(sidebar.MORPH_PT_stack.poll(FakeContext(bpy.context.object)))

    def test_menus_reference_real_operators(self):
        menus = addon_module("panels.menus")
        add_cylinder()
        for draw in (menus.MORPH_MT_object.draw,):
            log = []
            draw(Drawer(log), FakeContext(bpy.context.object))
            self.assertIn(("menu", "MORPH_MT_add_deformer"), log)
        log = []
        menus.draw_edit_vertices_menu(Drawer(log), None)
        self.assertIn(("operator", "morph.pull_seeds"), log)
        stack_ops = addon_module("operators.stack_ops")
        log = []
        stack_ops.MORPH_MT_add_deformer.draw(Drawer(log), None)
        kinds = addon_module("operators.kinds")
        self.assertEqual(sum(1 for e in log if e[0] == "operator"), len(kinds.KINDS))
        self.assertIn(("operator", "morph.add_ffd"), log)

    def test_every_operator_is_in_a_menu(self):
        """F3 searches menus: every Morph operator must be reachable from one."""
        menus = addon_module("panels.menus")
        add_cylinder()
        found, todo, seen = set(), ["MORPH_MT_object"], set()
        while todo:
            name = todo.pop()
            if name in seen:
                continue
            seen.add(name)
            log = []
            getattr(bpy.types, name).draw(Drawer(log), FakeContext(bpy.context.object))
            found |= {e[1] for e in log if e[0] == "operator"}
            todo += [e[1] for e in log if e[0] == "menu"]
        log = []
        menus.draw_edit_vertices_menu(Drawer(log), None)
        found |= {e[1] for e in log if e[0] == "operator"}
        registered = {getattr(bpy.types, n).bl_idname for n in dir(bpy.types)
                      if n.startswith("MORPH_OT_")}
        self.assertEqual(registered - found, set(), "operators in no menu")

    def test_morph_objects_shows_the_options_of_its_method(self):
        cls = bpy.types.MORPH_OT_morph_objects
        for method, shown, hidden in (('SPHERE', {"mapping", "use_features"}, {"slices"}),
                                      ('STAR', {"subdivisions"}, {"mapping", "rays"}),
                                      ('AUTO', {"subdivisions", "slices", "mapping"}, set())):
            log = []
            panel = Drawer(log)
            panel.method = method
            panel.topology = 'AUTO'
            panel.bl_rna = _operator_rna("morph.morph_objects")
            cls.draw(panel, bpy.context)
            drawn = {e[1] for e in log if e[0] == "prop"}
            self.assertLessEqual(shown | {"method", "animate"}, drawn, method)
            self.assertFalse(hidden & drawn, method)

    def test_deleted_lattice_offers_a_new_one(self):
        sidebar = addon_module("panels.sidebar")
        obj = add_cylinder()
        self.assertEqual(bpy.ops.morph.add_ffd(resolution=(3, 3, 3)), {'FINISHED'})
        d = obj.morph.deformers[0]
        bpy.data.objects.remove(d.lattice_object)
        bpy.context.view_layer.update()
        bpy.context.view_layer.objects.active = obj
        live = addon_module("operators.live")
        live.evaluate_object(obj, force=True)
        self.assertIn("no lattice", live.status(obj, d) or "")
        log = draw_panel(sidebar.MORPH_PT_deformer, FakeContext(obj))
        self.assertIn(("operator", "morph.add_ffd"), log)
        # The button's operator gives the same deformer a new fitted lattice.
        self.assertEqual(bpy.ops.morph.add_ffd(to_active=True), {'FINISHED'})
        self.assertEqual(len(obj.morph.deformers), 1)
        self.assertIsNotNone(d.lattice_object)
        self.assertIsNone(live.status(obj, d))
        bpy.ops.morph.add_deformer(kind='TWIST')
        with self.assertRaises(RuntimeError):
            bpy.ops.morph.add_ffd(to_active=True)

    def test_every_operator_and_property_has_a_tooltip(self):
        props = addon_module("operators.props")
        for cls in props.classes:
            for prop in cls.bl_rna.properties:
                if prop.identifier in {"rna_type", "name"} or prop.is_hidden:
                    continue
                self.assertTrue(prop.description, f"{cls.__name__}.{prop.identifier}")
        for name in dir(bpy.types):
            if name.startswith("MORPH_OT_"):
                cls = getattr(bpy.types, name)
                self.assertTrue(cls.__doc__ or getattr(cls, "bl_description", ""), name)
                self.assertTrue(cls.bl_idname.startswith("morph."), name)


if __name__ == "__main__":
    unittest.main()
