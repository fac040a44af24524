# SPDX-License-Identifier: GPL-3.0-or-later
"""Application handlers that keep every Morph stack live.

All handlers are ``@persistent`` (they survive loading files) and re-entrancy is
guarded in ``live`` (our own shape-key write triggers depsgraph updates that must
not evaluate again). Frame changes (playback, ``scene.frame_set``, animation
renders) evaluate the scene's stacks; depsgraph updates catch edits (a moved frame
object, a changed mesh); file load, undo and redo start from fresh caches.
"""

import bpy
from bpy.app.handlers import persistent

from . import continuity, live
from . import lattice as lattices_module


@persistent
def on_frame_change(scene, depsgraph=None):
    # One pass over the scene's objects for both steps (large scenes: see live).
    meshes, lattices = live.meshes_and_lattices(scene.objects)
    # Joined lattices first: an animated lattice drags its partner along every frame.
    keep_continuity(scene, None, lattices)
    live.evaluate_frame(scene, depsgraph, meshes)


@persistent
def on_depsgraph_update(scene, depsgraph):
    if live.is_busy():
        return
    changed = set()
    lattices = set()
    for update in depsgraph.updates:
        data = getattr(update.id, "original", update.id)
        if isinstance(data, bpy.types.Object) and data.type == 'LATTICE':
            lattices.add(data)
        elif isinstance(data, bpy.types.Lattice):
            lattices.update(o for o in scene.objects if o.data == data)
        if not update.is_updated_geometry:
            continue
        if isinstance(data, bpy.types.Object):
            if data.type == 'MESH':
                changed.add(data)
        elif isinstance(data, (bpy.types.Mesh, bpy.types.Key)):
            changed.update(obj for obj in scene.objects if obj.type == 'MESH'
                           and (obj.data == data or obj.data.shape_keys == data))
    # One batch reports the object, its mesh and its key: touch each object once.
    for obj in changed:
        live.touch(obj)
    if lattices:
        keep_continuity(scene, lattices)
    # Parameters edited in the UI evaluate through their update callbacks; moved frame
    # objects, mode switches and mesh edits are picked up here. Unchanged stacks are
    # skipped by their signature, so this is cheap.
    live.evaluate_all(scene, depsgraph)


def keep_continuity(scene, edited, lattices=None):
    """Joined lattices stay C0/C1 while either is edited or animated (``continuity``);
    ``lattices``: the scene's lattice objects when the caller already has them."""
    continuity.keep_continuity(scene.objects if lattices is None else lattices, edited,
                               live.suspended)


@persistent
def on_reset(*_args):
    """After loading a file, undo or redo: caches refer to old data; rebuild them."""
    live.clear_all()
    lattices_module.clear_cache()
    live.evaluate_all(force=True)


def _scene(args):
    return args[0] if args and isinstance(args[0], bpy.types.Scene) else bpy.context.scene


@persistent
def on_render_init(*args):
    """From here until the render ends, stacks use "show in render"."""
    live.render_active = True
    scene = _scene(args)
    for obj in scene.objects:
        if live.has_stack(obj) and obj.mode == 'EDIT':
            print(f"Morph: '{obj.name}' is in Edit Mode, its Morph stack is paused and "
                  "the render shows its rest shape; leave Edit Mode to render it")
    live.evaluate_all(scene)


@persistent
def on_render_done(*args):
    live.render_active = False
    live.evaluate_all(_scene(args))


#: files (paths) whose unbaked animated stacks were pointed out this session
_told = set()
#: what the last save found (the Bake & Apply panel shows it)
travel_notice = {}


def unbaked_animated(objects):
    return [o for o in objects if o.type == 'MESH' and live.stack_is_animated(o)]


@persistent
def on_save(*_args):
    """Saving a file with animated, unbaked stacks: tell the user once per file and
    session that render machines need Morph, or a bake (the Bake button is in the panel)."""
    found = unbaked_animated(bpy.data.objects)
    path = bpy.data.filepath
    travel_notice.clear()
    if not found:
        return
    names = ", ".join(f"'{o.name}'" for o in found[:3]) + (" ..." if len(found) > 3 else "")
    message = (f"Morph: {len(found)} animated stack(s) not baked ({names}): a machine that "
               "renders this file needs the Morph extension, or bake them first (Morph tab > "
               "Bake & Apply > Bake Morph Stack, or Object > Morph > Bake for Export)")
    for o in found:
        travel_notice[o.name] = message
    if path in _told:
        return
    _told.add(path)
    print(message)
    if bpy.app.background:
        return

    def draw(menu, _context):
        menu.layout.label(text=message[len("Morph: "):])
        menu.layout.operator("morph.bake_for_export", icon='RENDER_ANIMATION')

    def show():     # after the save has finished, in the window's own context
        wm = bpy.context.window_manager
        if wm is not None and wm.windows:
            wm.popup_menu(draw, title="Morph: render machines need Morph or a bake",
                          icon='INFO')
        return None

    bpy.app.timers.register(show, first_interval=0.1)


HANDLERS = (
    ("frame_change_post", on_frame_change),
    ("depsgraph_update_post", on_depsgraph_update),
    ("load_post", on_reset),
    ("undo_post", on_reset),
    ("redo_post", on_reset),
    ("render_init", on_render_init),
    ("render_complete", on_render_done),
    ("render_cancel", on_render_done),
    ("save_post", on_save),
)


def _remove(handler_list, func):
    # Also drop stale copies of our handlers left by a module reload.
    for h in list(handler_list):
        if h is func or (getattr(h, "__name__", None) == func.__name__
                         and getattr(h, "__module__", None) == func.__module__):
            handler_list.remove(h)


def _show_current_frame():
    """Enabling Morph on an open file: every stack shows the current frame at once (not
    only after the next frame change)."""
    try:
        scenes = list(bpy.data.scenes)
    except AttributeError:          # restricted data while Blender starts: load_post does it
        return None
    live.clear_all()
    # Animated Morph values could not be written while Morph's properties were not
    # registered: evaluate the animation of the current frame again first.
    scene = getattr(bpy.context, "scene", None)
    if scene is not None:
        try:
            scene.frame_set(scene.frame_current, subframe=scene.frame_subframe)
        except (RuntimeError, AttributeError, TypeError):
            pass
    for scene in scenes:
        live.evaluate_all(scene, force=True)
    return None


def register():
    for name, func in HANDLERS:
        handler_list = getattr(bpy.app.handlers, name)
        _remove(handler_list, func)
        handler_list.append(func)
    _show_current_frame()


def unregister():
    for name, func in HANDLERS:
        _remove(getattr(bpy.app.handlers, name), func)
    live.clear_all()
    live.render_active = False
