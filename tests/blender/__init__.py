# SPDX-License-Identifier: GPL-3.0-or-later
"""Tests that run inside Blender (or bpy) with the built zip installed.

Run them with ``python dev.py test`` or ``tests/run.py`` (see there); every
``tests/blender/test_*.py`` is picked up.
"""

import importlib
import os
import re

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def manifest_id(repo=REPO):
    """The extension's id, read from blender_manifest.toml (the one place it is spelled)."""
    with open(os.path.join(repo, "blender_manifest.toml"), encoding="utf-8") as fh:
        match = re.search(r'^id\s*=\s*"([^"]+)"', fh.read(), re.MULTILINE)
    return match.group(1)


# The installed add-on's module: extensions of the "user_default" repository are
# imported as bl_ext.user_default.<id>.
ADDON = f"bl_ext.user_default.{manifest_id()}"


def addon_module():
    """The installed Morph add-on's top-level module."""
    return importlib.import_module(ADDON)
