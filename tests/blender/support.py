# SPDX-License-Identifier: GPL-3.0-or-later
"""Shared helpers of the Blender tests: fresh scenes, reading evaluated meshes,
and the installed add-on's modules (tests drive the add-on as a user installed it)."""

import importlib
import os
import subprocess
import sys
import tempfile
import time
import unittest

import bpy
import numpy as np

from tests.blender import ADDON as ADDON_MODULE  # noqa: E402  (from the manifest)


def addon():
    return importlib.import_module(ADDON_MODULE)


def core(name):
    """A module of the installed add-on's numpy core, e.g. core('global_deform')."""
    return importlib.import_module(f"{ADDON_MODULE}.morph_addon.{name}")


def addon_module(name):
    """A module of the installed add-on, e.g. addon_module('operators.kinds')."""
    return importlib.import_module(f"{ADDON_MODULE}.{name}")


def live():
    return addon_module("operators.live")


def ensure_enabled():
    if ADDON_MODULE not in bpy.context.preferences.addons:
        bpy.ops.preferences.addon_enable(module=ADDON_MODULE)


def reset_scene():
    """An empty scene (factory settings) with the add-on enabled."""
    bpy.ops.wm.read_homefile(use_empty=True)
    ensure_enabled()
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = 1, 24
    scene.frame_set(1)
    return scene


def activate(obj):
    for other in bpy.context.view_layer.objects:
        other.select_set(False)
    bpy.context.view_layer.objects.active = obj
    obj.select_set(True)


def add_cylinder(vertices=12, depth=2.0, location=(0.0, 0.0, 0.0), name=None):
    bpy.ops.mesh.primitive_cylinder_add(vertices=vertices, depth=depth, location=location)
    obj = bpy.context.active_object
    if name:
        obj.name = name
    return obj


def add_grid(x=8, y=8, size=2.0, name=None):
    bpy.ops.mesh.primitive_grid_add(x_subdivisions=x, y_subdivisions=y, size=size)
    obj = bpy.context.active_object
    if name:
        obj.name = name
    return obj


def select_only(obj, indices):
    """Select exactly these vertices (Object Mode; edges and faces deselected)."""
    mesh = obj.data
    chosen = set(indices)
    for v in mesh.vertices:
        v.select = v.index in chosen
    for e in mesh.edges:
        e.select = False
    for p in mesh.polygons:
        p.select = False


def rest_positions(obj):
    mesh = obj.data
    co = np.empty(len(mesh.vertices) * 3, dtype=np.float32)
    mesh.vertices.foreach_get("co", co)
    return co.reshape(-1, 3).astype(np.float64)


def settle():
    """Let depsgraph updates run: the first reports edits to Morph's handler, which
    writes its result; the second evaluates that write (as a UI redraw would)."""
    for _ in range(3):
        bpy.context.view_layer.update()


def evaluated_positions(obj, depsgraph=None):
    depsgraph = depsgraph or bpy.context.evaluated_depsgraph_get()
    mesh = obj.evaluated_get(depsgraph).data
    co = np.empty(len(mesh.vertices) * 3, dtype=np.float32)
    mesh.vertices.foreach_get("co", co)
    return co.reshape(-1, 3).astype(np.float64)


def key_snapshot(obj):
    """Every user-visible piece of the mesh: vertex coordinates and all shape keys."""
    mesh = obj.data
    snap = {"vertices": rest_positions(obj)}
    if mesh.shape_keys is not None:
        for kb in mesh.shape_keys.key_blocks:
            co = np.empty(len(kb.points) * 3, dtype=np.float32)
            kb.points.foreach_get("co", co)
            snap[kb.name] = (co.copy(), kb.value, kb.mute, kb.relative_key.name)
    return snap


def add_deformer(kind, **settings):
    result = bpy.ops.morph.add_deformer(kind=kind)
    assert result == {'FINISHED'}, result
    obj = bpy.context.object
    d = obj.morph.deformers[obj.morph.active_index]
    for name, value in settings.items():
        setattr(d, name, value)
    return d


def add_seeded_warp(obj, seeds):
    """A Warp deformer on ``obj`` (active) whose seeds are the vertices ``seeds``, assigned
    as a user does: select them, Edit Mode, Add Warp, Assign Seeds, back to Object Mode."""
    select_only(obj, seeds)
    bpy.ops.object.mode_set(mode='EDIT')
    d = add_deformer('WARP')
    assert bpy.ops.morph.warp_assign_seeds() == {'FINISHED'}
    bpy.ops.object.mode_set(mode='OBJECT')
    return d


def run_undoable(op_name, **props):
    """Run ``bpy.ops.morph.<op_name>`` as the UI does: an operator flagged UNDO gets an
    undo step pushed after it (Python calls in background mode push none themselves)."""
    cls = getattr(bpy.types, "MORPH_OT_" + op_name)
    assert 'UNDO' in cls.bl_options, f"{op_name} must be undoable"
    result = getattr(bpy.ops.morph, op_name)(**props)
    assert result == {'FINISHED'}, (op_name, result)
    bpy.ops.ed.undo_push(message=cls.bl_label)
    return result


def path(d, prop):
    """Data path of a deformer's property on its object (for keyframe_insert)."""
    return d.path_from_id(prop)


class MorphTestCase(unittest.TestCase):
    atol = 2e-5

    def setUp(self):
        self.scene = reset_scene()

    def assertClose(self, got, expected, atol=None, msg=None):
        got = np.asarray(got, dtype=np.float64)
        expected = np.asarray(expected, dtype=np.float64)
        self.assertEqual(got.shape, expected.shape, msg)
        err = float(np.max(np.abs(got - expected))) if got.size else 0.0
        self.assertLessEqual(err, self.atol if atol is None else atol,
                             f"max deviation {err:g}" + (f": {msg}" if msg else ""))

    def assertNotClose(self, got, expected, atol=1e-3, msg=None):
        err = float(np.max(np.abs(np.asarray(got) - np.asarray(expected))))
        self.assertGreater(err, atol, msg or "expected a visible deformation")


# -- fresh Blender processes and captured console output (reliability tests) --------
def fresh_blender_command(script):
    """The command that runs the Python source ``script`` in a new Blender process that
    sees the same installed add-on (same BLENDER_USER_RESOURCES): the venv's Python when
    Blender is the bpy module, the Blender binary in the background otherwise. The script
    enables the add-on itself (a fresh process starts with factory settings)."""
    binary = bpy.app.binary_path
    if binary and "python" not in os.path.basename(sys.executable).lower():
        return [binary, "--background", "--factory-startup", "--python-expr", script]
    return [sys.executable, "-c", script]


def run_fresh(script, timeout=120):
    """Run ``script`` in a fresh Blender process; returns (CompletedProcess, seconds).
    A process still running after ``timeout`` seconds is killed and
    ``subprocess.TimeoutExpired`` is raised (a hang is a failure, not a wait)."""
    start = time.monotonic()
    proc = subprocess.run(fresh_blender_command(script), capture_output=True, text=True,
                          timeout=timeout, env=dict(os.environ))
    return proc, time.monotonic() - start


#: Lines a Python traceback prints (Blender prints handler exceptions the same way).
TRACEBACK_MARKERS = ("Traceback (most recent call last)",)


def tracebacks(text):
    """The tracebacks found in console output, each with a few lines after its header."""
    lines = text.splitlines()
    return ["\n".join(lines[i:i + 12]) for i, line in enumerate(lines)
            if any(m in line for m in TRACEBACK_MARKERS)]


class captured_stderr:
    """``with captured_stderr() as cap: ...`` then ``cap.text``: everything written to the
    process's standard error meanwhile, at the file-descriptor level (so what Blender's C
    code prints, e.g. a handler's traceback, is caught too). It is echoed to the real
    stderr afterwards, so nothing is hidden from the console."""

    def __enter__(self):
        sys.stderr.flush()
        self._file = tempfile.TemporaryFile(mode="w+b")
        self._saved = os.dup(2)
        os.dup2(self._file.fileno(), 2)
        self.text = ""
        return self

    def __exit__(self, *_exc):
        sys.stderr.flush()
        os.dup2(self._saved, 2)
        os.close(self._saved)
        self._file.seek(0)
        self.text = self._file.read().decode("utf-8", "replace")
        self._file.close()
        if self.text:
            sys.stderr.write(self.text)
            sys.stderr.flush()
        return False


def addon_handler_counts():
    """For every list in bpy.app.handlers, how many of its functions are the add-on's."""
    counts = {}
    for name in dir(bpy.app.handlers):
        value = getattr(bpy.app.handlers, name)
        if isinstance(value, list):
            counts[name] = sum(1 for fn in value
                               if (getattr(fn, "__module__", "") or "").startswith(ADDON_MODULE))
    return counts
