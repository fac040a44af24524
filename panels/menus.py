# SPDX-License-Identifier: GPL-3.0-or-later
"""Morph entries in Blender's menus, so every operator is also found by F3 search."""

import bpy


class MORPH_MT_object(bpy.types.Menu):
    bl_idname = "MORPH_MT_object"
    bl_label = "Morph"

    def draw(self, _context):
        layout = self.layout
        layout.menu("MORPH_MT_add_deformer", icon='ADD')
        layout.operator("morph.add_ffd", icon='LATTICEDATA')
        layout.operator("morph.add_blend_space", icon='SHAPEKEY_DATA')
        layout.operator("morph.remove_deformer", icon='REMOVE')
        layout.operator("morph.duplicate_deformer", icon='DUPLICATE')
        layout.operator("morph.move_deformer", text="Move Deformer Up",
                        icon='TRIA_UP').direction = 'UP'
        layout.operator("morph.move_deformer", text="Move Deformer Down",
                        icon='TRIA_DOWN').direction = 'DOWN'
        layout.operator("morph.bind_deformer", icon='FILE_REFRESH')
        layout.menu("MORPH_MT_lattice", icon='LATTICEDATA')
        layout.menu("MORPH_MT_blend_space", icon='SHAPEKEY_DATA')
        layout.separator()
        layout.operator("morph.bake_stack", icon='RENDER_ANIMATION')
        layout.operator("morph.bake_for_export", icon='EXPORT')
        layout.operator("morph.free_bake", icon='TRASH')
        layout.operator("morph.apply_stack", icon='CHECKMARK')
        layout.operator("morph.capture_shape_key", icon='SHAPEKEY_DATA')
        layout.operator("morph.in_between_targets", icon='IPO_LINEAR')
        layout.separator()
        layout.operator("morph.morph_objects", icon='MOD_MESHDEFORM')
        layout.operator("morph.refresh_stack", icon='FILE_REFRESH')
        layout.operator("morph.make_single_user", icon='UNLINKED')


class MORPH_MT_lattice(bpy.types.Menu):
    bl_idname = "MORPH_MT_lattice"
    bl_label = "FFD Lattice"
    bl_description = "Tools for the active FFD deformer's lattice and for pairs of lattices"

    def draw(self, _context):
        layout = self.layout
        layout.operator("morph.ffd_set_resolution", icon='MOD_LATTICE')
        layout.operator("morph.ffd_drag_points", icon='RESTRICT_SELECT_OFF')
        layout.operator("morph.ffd_simulate", icon='PHYSICS')
        layout.operator("morph.ffd_join_lattices", icon='AUTOMERGE_ON')


class MORPH_MT_blend_space(bpy.types.Menu):
    bl_idname = "MORPH_MT_blend_space"
    bl_label = "Blend Space"
    bl_description = "Shape keys placed at points and mixed by one keyframable position"

    def draw(self, _context):
        layout = self.layout
        layout.operator("morph.add_blend_space", icon='ADD')
        layout.operator("morph.add_blend_target", icon='SHAPEKEY_DATA')
        layout.operator("morph.remove_blend_target", icon='REMOVE')
        layout.operator("morph.zero_blend_target_keys", icon='CHECKMARK')


def draw_object_menu(self, _context):
    self.layout.menu(MORPH_MT_object.bl_idname)


def draw_edit_vertices_menu(self, _context):
    layout = self.layout
    layout.separator()
    layout.operator("morph.pull_seeds", icon='MOD_WARP')
    layout.operator("morph.warp_assign_seeds", icon='VERTEXSEL')


classes = (MORPH_MT_lattice, MORPH_MT_blend_space, MORPH_MT_object)


def register():
    for cls in classes:
        bpy.utils.register_class(cls)
    bpy.types.VIEW3D_MT_object.append(draw_object_menu)
    bpy.types.VIEW3D_MT_edit_mesh_vertices.append(draw_edit_vertices_menu)


def unregister():
    bpy.types.VIEW3D_MT_edit_mesh_vertices.remove(draw_edit_vertices_menu)
    bpy.types.VIEW3D_MT_object.remove(draw_object_menu)
    for cls in reversed(classes):
        bpy.utils.unregister_class(cls)
