# SPDX-License-Identifier: GPL-3.0-or-later
"""Blender side of Morph: properties, operators and the live evaluation of stacks."""

import bpy

_modules = (
    "props",
    "stack_ops",
    "warp_ops",
    "ffd_ops",
    "planar_ops",
    "morph_ops",
    "blend_ops",
    "bake_ops",
    "export_ops",
    "handlers",
)

register, unregister = bpy.utils.register_submodule_factory(__name__, _modules)
