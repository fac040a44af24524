# SPDX-License-Identifier: GPL-3.0-or-later
"""The Morph demo: one scene with every technique of docs/techniques.md (``make_demo.py``), its
building blocks (``kit.py``), the table of exhibits (``exhibits.py``), the picture gallery,
contact sheet and animation (``gallery.py``) and a small GIF encoder (``gif.py``).

Not part of the add-on (the zip leaves ``demo/`` out); it needs Blender's ``bpy`` and
drives the installed add-on through its operators, as a user would."""
