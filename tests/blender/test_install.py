# SPDX-License-Identifier: GPL-3.0-or-later
"""The installed extension: enabled, clean on disk, and clean to disable/re-enable."""

import os
import unittest

import addon_utils
import bpy

from tests.blender import ADDON, addon_module

# Names that must not be shipped (anywhere in the installed folder).
DEV_NAMES = {"tests", "dev.py", ".ci", ".git", ".gitignore", ".venv", "dist", "demo",
             "docs", "bench"}
CYCLES = 3


def _walk_subclasses(cls, seen):
    for sub in cls.__subclasses__():
        if sub not in seen:
            seen.add(sub)
            _walk_subclasses(sub, seen)
    return seen


def _from_addon(obj):
    module = getattr(obj, "__module__", None) or ""
    return module == ADDON or module.startswith(ADDON + ".")


def handler_counts():
    """Length of every list in bpy.app.handlers."""
    counts = {}
    for name in dir(bpy.app.handlers):
        value = getattr(bpy.app.handlers, name)
        if isinstance(value, list):
            counts[name] = len(value)
    return counts


def addon_handlers():
    """Handlers defined by the add-on's modules, as "list: function"."""
    found = []
    for name in dir(bpy.app.handlers):
        value = getattr(bpy.app.handlers, name)
        if isinstance(value, list):
            found += [f"{name}: {getattr(fn, '__qualname__', fn)}" for fn in value if _from_addon(fn)]
    return sorted(found)


def morph_type_names():
    """Classes registered in bpy.types under a MORPH_ name (operators, panels, menus...)."""
    return sorted(name for name in dir(bpy.types) if name.startswith("MORPH_"))


def registered_addon_classes():
    """Classes of the add-on's modules that are registered with Blender right now
    (this also catches PropertyGroups, which don't appear in bpy.types)."""
    return sorted(f"{cls.__module__}.{cls.__qualname__}"
                  for cls in _walk_subclasses(bpy.types.bpy_struct, set())
                  if _from_addon(cls) and getattr(cls, "is_registered", False))


def id_type_properties():
    """RNA property names of every ID type in bpy.types (Object, Scene, Mesh, ...)."""
    props = {}
    for name in dir(bpy.types):
        cls = getattr(bpy.types, name, None)
        if isinstance(cls, type) and issubclass(cls, bpy.types.ID) and not _from_addon(cls):
            props[name] = sorted(cls.bl_rna.properties.keys())
    return props


def addon_keymap_items():
    keyconfig = bpy.context.window_manager.keyconfigs.addon
    if keyconfig is None:  # no add-on keyconfig in some background sessions
        return 0
    return sum(len(km.keymap_items) for km in keyconfig.keymaps)


def registration_state():
    return {
        "handler counts": handler_counts(),
        "add-on handlers": addon_handlers(),
        "MORPH_ types": morph_type_names(),
        "registered add-on classes": registered_addon_classes(),
        "ID type properties": id_type_properties(),
        "add-on keymap items": addon_keymap_items(),
    }


def state_differences(before, after):
    """Readable differences between two registration_state() results."""
    out = []
    for key in before:
        a, b = before[key], after[key]
        if a == b:
            continue
        if isinstance(a, dict):
            for name in sorted(set(a) | set(b)):
                x, y = a.get(name), b.get(name)
                if x != y:
                    if isinstance(x, list) and isinstance(y, list):
                        added, removed = sorted(set(y) - set(x)), sorted(set(x) - set(y))
                        out.append(f"{key}: {name}: added {added}, removed {removed}")
                    else:
                        out.append(f"{key}: {name}: {x} -> {y}")
        elif isinstance(a, list):
            out.append(f"{key}: added {sorted(set(b) - set(a))}, removed {sorted(set(a) - set(b))}")
        else:
            out.append(f"{key}: {a} -> {b}")
    return out


def is_enabled():
    return ADDON in bpy.context.preferences.addons and addon_utils.check(ADDON)[1]


def enable():
    result = bpy.ops.preferences.addon_enable(module=ADDON)
    if result != {"FINISHED"} or not is_enabled():
        raise AssertionError(f"{ADDON} is not enabled after addon_enable ({result})")


def disable():
    result = bpy.ops.preferences.addon_disable(module=ADDON)
    if result != {"FINISHED"} or is_enabled():
        raise AssertionError(f"{ADDON} is still enabled after addon_disable ({result})")


class InstallTest(unittest.TestCase):
    def test_addon_enabled_and_importable(self):
        self.assertIn(ADDON, bpy.context.preferences.addons)
        _loaded_default, loaded_state = addon_utils.check(ADDON)
        self.assertTrue(loaded_state, f"{ADDON} is not loaded")
        module = addon_module()
        self.assertTrue(callable(getattr(module, "register", None)))
        self.assertTrue(callable(getattr(module, "unregister", None)))

    def test_installed_from_the_user_repository(self):
        folder = os.path.realpath(os.path.dirname(addon_module().__file__))
        repo = os.path.realpath(os.path.join(bpy.utils.user_resource("EXTENSIONS"), "user_default"))
        self.assertEqual(os.path.dirname(folder), repo)
        self.assertEqual(os.path.basename(folder), "morph")

    def test_installed_files_have_no_dev_files(self):
        folder = os.path.dirname(addon_module().__file__)
        for name in ("__init__.py", "blender_manifest.toml", "LICENSE"):
            self.assertTrue(os.path.isfile(os.path.join(folder, name)), f"{name} not installed")
        shipped = []
        for root, dirs, files in os.walk(folder):
            rel = os.path.relpath(root, folder)
            for name in dirs + files:
                if name in DEV_NAMES or name.endswith((".zip", ".blend1")):
                    shipped.append(os.path.normpath(os.path.join(rel, name)))
        self.assertEqual(shipped, [], "development files were installed")


class ReEnableTest(unittest.TestCase):
    """Disabling must undo everything enabling did, every time."""

    def tearDown(self):
        if not is_enabled():
            enable()  # leave the add-on enabled for the other tests

    def test_disable_enable_cycles_leave_nothing_behind(self):
        self.assertTrue(is_enabled())
        enabled_state = registration_state()

        disable()
        disabled_state = registration_state()
        self.assert_disabled_clean(disabled_state)

        for cycle in range(1, CYCLES + 1):
            with self.subTest(cycle=cycle):
                enable()
                self.assertEqual(state_differences(enabled_state, registration_state()), [],
                                 f"enabling again (cycle {cycle}) did not restore the enabled state")
                disable()
                state = registration_state()
                self.assert_disabled_clean(state)
                self.assertEqual(state_differences(disabled_state, state), [],
                                 f"disable (cycle {cycle}) left something behind")

        enable()
        self.assertEqual(handler_counts(), enabled_state["handler counts"],
                         "bpy.app.handlers grew over the disable/enable cycles")

    def assert_disabled_clean(self, state):
        self.assertEqual(state["add-on handlers"], [], "handlers left after disable")
        self.assertEqual(state["MORPH_ types"], [], "MORPH_ classes left in bpy.types after disable")
        self.assertEqual(state["registered add-on classes"], [], "classes still registered after disable")
        self.assertFalse(hasattr(bpy.types.Object, "morph"), "bpy.types.Object.morph left after disable")
        self.assertNotIn("morph", bpy.types.Object.bl_rna.properties.keys(),
                         "Object RNA property 'morph' left after disable")


if __name__ == "__main__":
    unittest.main()
