# SPDX-License-Identifier: GPL-3.0-or-later
"""The "Morph" tab of the 3D Viewport sidebar: the deformer stack like the modifier panel."""

import bpy

from ..operators import ffd_ops, kinds, live


def _frame(layout, d):
    layout.prop(d, "frame_object")
    layout.prop(d, "axis", expand=True)


def _limits(layout, d):
    layout.prop(d, "use_limits")
    col = layout.column(align=True)
    col.active = d.use_limits
    col.prop(d, "limit_min", text="Limits Min")
    col.prop(d, "limit_max", text="Max")


def draw_taper(layout, _obj, d):
    _frame(layout, d)
    col = layout.column(align=True)
    col.prop(d, "start_scale", text="Scale Start")
    col.prop(d, "end_scale", text="End")
    _limits(layout, d)


def draw_twist(layout, _obj, d):
    _frame(layout, d)
    layout.prop(d, "twist_factor")
    _limits(layout, d)


def draw_bend(layout, _obj, d):
    _frame(layout, d)
    layout.prop(d, "bend_direction", expand=True)
    layout.prop(d, "bend_rate")
    layout.prop(d, "bend_center")
    _limits(layout, d)


def draw_matrix_field(layout, _obj, d):
    layout.prop(d, "frame_object")
    layout.label(text="p' = M(p) p, entries in x, y, z, t (seconds), a, b, c")
    grid = layout.grid_flow(row_major=True, columns=3, even_columns=True, align=True)
    for entry in kinds.MATRIX_ENTRIES:
        grid.prop(d, entry, text="")
    col = layout.column(align=True)
    col.prop(d, "param_a")
    col.prop(d, "param_b")
    col.prop(d, "param_c")


def draw_warp(layout, obj, d):
    layout.prop(d, "frame_object")
    layout.prop_search(d, "seed_group", obj, "vertex_groups")
    if obj.mode == 'EDIT':
        layout.operator("morph.warp_assign_seeds", icon='VERTEXSEL')
    else:
        layout.operator("morph.bind_deformer", icon='FILE_REFRESH', text="Rebind")
    layout.prop(d, "displacement")
    layout.prop(d, "reach")
    layout.prop(d, "shape")
    layout.prop(d, "metric")


def draw_ffd(layout, _obj, d):
    layout.prop(d, "lattice_object")
    layout.prop(d, "ffd_final")
    layout.prop(d, "ffd_parent")
    layout.prop(d, "ffd_outside")
    row = layout.row()
    row.active = d.ffd_outside == 'FALLOFF'
    row.prop(d, "ffd_falloff")
    col = layout.column(align=True)
    col.operator("morph.ffd_set_resolution", icon='LATTICEDATA')
    col.operator("morph.ffd_drag_points", icon='RESTRICT_SELECT_OFF')
    col.operator("morph.ffd_simulate", icon='PHYSICS')


def draw_grid2d(layout, _obj, d):
    layout.prop(d, "grid_object")
    if d.grid_object is not None and d.grid_object.type == 'LATTICE':
        data = d.grid_object.data
        layout.label(text=f"{data.points_u - 1} x {data.points_v - 1} cells, "
                          "edit the grid in Edit Mode", icon='MESH_GRID')


def draw_polyline(layout, _obj, d):
    layout.prop(d, "curve_object")
    bound = len(d.polyline_rest)
    layout.label(text=f"Bound to {bound} polyline points" if bound else "Not bound",
                 icon='LINKED' if bound else 'UNLINKED')
    layout.operator("morph.bind_deformer", icon='FILE_REFRESH', text="Bind")


def draw_blend_space(layout, obj, d):
    layout.prop(d, "blend_dimensions", expand=True)
    layout.prop(d, "blend_control")
    col = layout.column()
    col.active = d.blend_control is None
    one_d = d.blend_dimensions == '1D'
    if one_d:
        col.prop(d, "blend_position", index=0, text="Position")
    else:
        col.prop(d, "blend_position")
    row = layout.row()
    row.template_list("MORPH_UL_blend_targets", "", d, "blend_targets", d,
                      "blend_active_target", rows=3)
    side = row.column(align=True)
    side.operator("morph.add_blend_target", icon='ADD', text="")
    side.operator("morph.remove_blend_target", icon='REMOVE', text="")
    kind = kinds.KINDS['BLEND_SPACE']
    if kind.keys_with_value(obj, d):
        layout.operator("morph.zero_blend_target_keys", icon='ERROR')
    try:
        weights, _ = kind.weights(d)
        position = kind.position(d)
    except kinds.DeformerError:
        return          # the status above says why
    box = layout.box()
    col = box.column(align=True)
    where = f"{position[0]:.3g}" if one_d else f"({position[0]:.3g}, {position[1]:.3g})"
    col.label(text=f"Weights at {where}", icon='SHAPEKEY_DATA')
    for t, w in zip(d.blend_targets, weights):
        if w > 5e-4:
            split = col.split(factor=0.7)
            split.label(text=kind.label_of(t))
            split.label(text=f"{w:.3f}")
    rest = sum(1 for w in weights if w <= 5e-4)
    if rest:
        col.label(text=f"{rest} other target{'s' if rest != 1 else ''} at 0")


#: kind id -> function drawing that kind's settings
DRAW_SETTINGS = {
    'TAPER': draw_taper,
    'TWIST': draw_twist,
    'BEND': draw_bend,
    'MATRIX_FIELD': draw_matrix_field,
    'WARP': draw_warp,
    'FFD': draw_ffd,
    'GRID2D': draw_grid2d,
    'POLYLINE': draw_polyline,
    'BLEND_SPACE': draw_blend_space,
}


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
        problem = ffd_ops.continuity_problems.get(context.object.name)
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
            if message.startswith(("Needs rebind", "Not bound")):
                box.operator("morph.bind_deformer", icon='FILE_REFRESH', text="Rebind")
            elif d.kind == 'FFD' and (d.lattice_object is None
                                      or not kinds.in_scene(d.lattice_object)):
                box.operator("morph.add_ffd", icon='LATTICEDATA',
                             text="New Lattice").to_active = True
        layout.prop(d, "strength", slider=True)
        draw = DRAW_SETTINGS.get(d.kind)
        if draw is not None:
            draw(layout, obj, d)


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
            layout.operator("morph.bake_stack", icon='RENDER_ANIMATION')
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
