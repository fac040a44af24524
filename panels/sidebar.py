# SPDX-License-Identifier: GPL-3.0-or-later
"""The "Morph" tab of the 3D Viewport sidebar: the deformer stack like the modifier panel."""

import bpy

from ..operators import continuity, handlers, kinds, live


class MORPH_UL_deformers(bpy.types.UIList):
    """The Morph stack, one row per deformer, like the modifier list"""

    def draw_item(self, _context, layout, data, item, _icon, _active_data, _active_prop, _index):
        kind = kinds.KINDS.get(item.kind)
        row = layout.row(align=True)
        message = live.status(data.id_data, item)
        row.prop(item, "name", text="", emboss=False,
                 icon='ERROR' if message else (kind.icon if kind else 'QUESTION'))
        row.prop(item, "enabled", text="", emboss=False,
                 icon='CHECKBOX_HLT' if item.enabled else 'CHECKBOX_DEHLT')
        row.prop(item, "show_viewport", text="", emboss=False,
                 icon='RESTRICT_VIEW_OFF' if item.show_viewport else 'RESTRICT_VIEW_ON')
        row.prop(item, "show_render", text="", emboss=False,
                 icon='RESTRICT_RENDER_OFF' if item.show_render else 'RESTRICT_RENDER_ON')


class MORPH_UL_blend_targets(bpy.types.UIList):
    """The targets of a blend space: shape key (empty: the base) and point"""

    def draw_item(self, _context, layout, data, item, _icon, _active_data, _active_prop, _index):
        row = layout.row(align=True)
        keys = data.id_data.data.shape_keys if data.id_data.type == 'MESH' else None
        if not item.key:
            row.label(text="Base", icon='MESH_DATA')
        if keys is not None:
            row.prop_search(item, "key", keys, "key_blocks", text="",
                            icon='NONE' if not item.key else 'SHAPEKEY_DATA')
        else:
            row.prop(item, "key", text="")
        if data.blend_dimensions == '1D':
            row.prop(item, "point", index=0, text="")
        else:
            row.prop(item, "point", text="")


class _MorphPanel:
    bl_space_type = 'VIEW_3D'
    bl_region_type = 'UI'
    bl_category = "Morph"

    @classmethod
    def poll(cls, context):
        obj = context.object
        return obj is not None and obj.type == 'MESH'


class MORPH_PT_lattice(bpy.types.Panel):
    """Morph settings of a control lattice: continuity with an adjacent lattice"""
    bl_space_type = 'VIEW_3D'
    bl_region_type = 'UI'
    bl_category = "Morph"
    bl_label = "FFD Lattice"
    bl_idname = "MORPH_PT_lattice"

    @classmethod
    def poll(cls, context):
        obj = context.object
        return obj is not None and obj.type == 'LATTICE'

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        settings = context.object.morph
        problem = continuity.continuity_problems.get(context.object.name)
        if problem and settings.continuity_partner is not None:
            layout.label(text=problem, icon='ERROR')
        layout.prop(settings, "continuity_partner")
        col = layout.column()
        col.active = settings.continuity_partner is not None
        col.prop(settings, "continuity_order", expand=True)
        col.prop(settings, "continuity_axis", expand=True)
        col.prop(settings, "continuity_live")
        layout.operator("morph.ffd_join_lattices", icon='LINKED')


class MORPH_PT_stack(_MorphPanel, bpy.types.Panel):
    bl_label = "Morph Stack"
    bl_idname = "MORPH_PT_stack"

    def draw_header(self, context):
        self.layout.prop(context.object.morph, "enabled", text="")

    def draw(self, context):
        layout = self.layout
        obj = context.object
        stack = obj.morph
        message = live.status(obj)
        if message:
            layout.label(text=message, icon='INFO')
        if live.mesh_users(obj):
            box = layout.box()
            box.label(text=f"Mesh '{obj.data.name}' is shared with "
                           f"{len(live.mesh_users(obj))} other object(s)", icon='LINKED')
            box.operator("morph.make_single_user", icon='UNLINKED')
        row = layout.row()
        row.template_list("MORPH_UL_deformers", "", stack, "deformers", stack, "active_index",
                          rows=4)
        col = row.column(align=True)
        col.menu("MORPH_MT_add_deformer", icon='ADD', text="")
        col.operator("morph.remove_deformer", icon='REMOVE', text="")
        col.separator()
        col.operator("morph.duplicate_deformer", icon='DUPLICATE', text="")
        col.separator()
        col.operator("morph.move_deformer", icon='TRIA_UP', text="").direction = 'UP'
        col.operator("morph.move_deformer", icon='TRIA_DOWN', text="").direction = 'DOWN'


class MORPH_PT_deformer(_MorphPanel, bpy.types.Panel):
    bl_label = "Deformer"
    bl_idname = "MORPH_PT_deformer"
    bl_parent_id = "MORPH_PT_stack"

    @classmethod
    def poll(cls, context):
        return super().poll(context) and context.object.morph.active is not None

    def draw_header(self, context):
        d = context.object.morph.active
        kind = kinds.KINDS.get(d.kind)
        self.layout.label(text=kind.label if kind else d.kind, icon=kind.icon if kind else 'NONE')

    def draw(self, context):
        obj = context.object
        d = obj.morph.active
        layout = self.layout
        layout.use_property_split = True
        layout.use_property_decorate = True
        message = live.status(obj, d)
        if message:
            box = layout.box()
            box.label(text=message, icon='ERROR')
            if live.status_code(obj, d) == live.NEEDS_BIND:
                box.operator("morph.bind_deformer", icon='FILE_REFRESH', text="Rebind")
            elif d.kind == 'FFD' and (d.lattice_object is None
                                      or not kinds.in_scene(d.lattice_object)):
                box.operator("morph.add_ffd", icon='LATTICEDATA',
                             text="New Lattice").to_active = True
        layout.prop(d, "strength", slider=True)
        kind = kinds.KINDS.get(d.kind)
        if kind is not None:
            kind.draw(layout, obj, d)


class MORPH_PT_deformer_mask(_MorphPanel, bpy.types.Panel):
    bl_label = "Mask"
    bl_idname = "MORPH_PT_deformer_mask"
    bl_parent_id = "MORPH_PT_deformer"
    bl_options = {'DEFAULT_CLOSED'}

    def draw(self, context):
        obj = context.object
        d = obj.morph.active
        layout = self.layout
        layout.use_property_split = True
        row = layout.row(align=True)
        row.prop_search(d, "vertex_group", obj, "vertex_groups", text="Vertex Group")
        row.prop(d, "invert_vertex_group", text="", icon='ARROW_LEFTRIGHT')


class MORPH_PT_bake(_MorphPanel, bpy.types.Panel):
    bl_label = "Bake & Apply"
    bl_idname = "MORPH_PT_bake"
    bl_parent_id = "MORPH_PT_stack"
    bl_options = {'DEFAULT_CLOSED'}

    def draw(self, context):
        obj = context.object
        layout = self.layout
        if obj.morph.baked:
            layout.label(text="Baked to shape keys", icon='CHECKMARK')
            layout.operator("morph.free_bake", icon='TRASH')
        else:
            notice = handlers.travel_notice.get(obj.name)
            if notice:
                layout.label(text="Render machines need Morph or a bake", icon='INFO')
            layout.operator("morph.bake_stack", icon='RENDER_ANIMATION')
            layout.operator("morph.bake_for_export", icon='EXPORT')
            layout.operator("morph.apply_stack", icon='CHECKMARK')
        layout.operator("morph.refresh_stack", icon='FILE_REFRESH')


class MORPH_PT_shapes(_MorphPanel, bpy.types.Panel):
    bl_label = "Shapes & Morphing"
    bl_idname = "MORPH_PT_shapes"
    bl_parent_id = "MORPH_PT_stack"
    bl_options = {'DEFAULT_CLOSED'}

    def draw(self, context):
        layout = self.layout
        obj = context.object
        col = layout.column(align=True)
        col.operator("morph.capture_shape_key", icon='SHAPEKEY_DATA')
        col.operator("morph.in_between_targets", icon='IPO_LINEAR')
        col.operator("morph.morph_objects", icon='MOD_MESHDEFORM')
        for prop, text in (("morph_factor", "Morph Factor"), ("blend", "In-Between Slider")):
            if prop in obj:
                layout.prop(obj, f'["{prop}"]', text=text, slider=True)


class MORPH_PT_tools(_MorphPanel, bpy.types.Panel):
    bl_label = "Edit Mode Tools"
    bl_idname = "MORPH_PT_tools"

    @classmethod
    def poll(cls, context):
        return super().poll(context) and context.mode == 'EDIT_MESH'

    def draw(self, _context):
        col = self.layout.column(align=True)
        col.operator("morph.pull_seeds", icon='MOD_WARP')
        col.operator("morph.warp_assign_seeds", icon='VERTEXSEL')


classes = (
    MORPH_UL_deformers,
    MORPH_UL_blend_targets,
    MORPH_PT_lattice,
    MORPH_PT_stack,
    MORPH_PT_deformer,
    MORPH_PT_deformer_mask,
    MORPH_PT_bake,
    MORPH_PT_shapes,
    MORPH_PT_tools,
)

register, unregister = bpy.utils.register_classes_factory(classes)
