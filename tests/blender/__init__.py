# SPDX-License-Identifier: GPL-3.0-or-later
"""Tests that run inside Blender (or bpy) with the built zip installed.

Run them with ``python dev.py test`` or ``tests/run.py`` (see there); every
``tests/blender/test_*.py`` is picked up.
"""

import importlib

# The installed add-on's module: extensions of the "user_default" repository are
# imported as bl_ext.user_default.<id>.
ADDON = "bl_ext.user_default.morph"


def addon_module():
    """The installed Morph add-on's top-level module."""
    return importlib.import_module(ADDON)
