# SPDX-License-Identifier: GPL-3.0-or-later
"""Checks of the demo (run by ``python dev.py test`` as its own step, with Blender 5.3)."""
