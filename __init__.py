# SPDX-License-Identifier: GPL-3.0-or-later
"""Morph: classic object deformation and shape interpolation for Blender.

This file only registers. The deformation maths lives in ``morph_addon`` (pure
numpy, no bpy), the Blender side in ``operators`` and the sidebar UI in ``panels``.
"""

import bpy

register, unregister = bpy.utils.register_submodule_factory(__name__, ("operators", "panels"))

# Blender's glTF exporter calls an enabled add-on's module-level glTF2_pre_export_callback:
# an export of unbaked animated stacks says why it holds one frame (operators/export_ops).
from .operators.export_ops import glTF2_pre_export_callback  # noqa: E402,F401
