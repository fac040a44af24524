# SPDX-License-Identifier: GPL-3.0-or-later
"""Morph: classic object deformation and shape interpolation for Blender.

This file only registers. The deformation maths lives in ``morph_addon`` (pure
numpy, no bpy), the Blender side in ``operators`` and the sidebar UI in ``panels``.
"""

import bpy

register, unregister = bpy.utils.register_submodule_factory(__name__, ("operators", "panels"))
