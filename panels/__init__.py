# SPDX-License-Identifier: GPL-3.0-or-later
"""Sidebar UI of Morph (View3D > Sidebar > Morph)."""

import bpy

_modules = ("sidebar", "menus", "overlays")

register, unregister = bpy.utils.register_submodule_factory(__name__, _modules)
