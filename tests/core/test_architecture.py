# SPDX-License-Identifier: GPL-3.0-or-later
"""The add-on's modules import each other without cycles (also through imports inside
functions), and the numpy core imports nothing of Blender (issue 13)."""

import ast
import os
import unittest

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
PACKAGES = ("operators", "panels", "morph_addon")
BLENDER_MODULES = {"bpy", "bmesh", "mathutils", "gpu", "gpu_extras", "bpy_extras"}


def modules():
    """{dotted name: path} of every module of the add-on (relative to the repository)."""
    found = {}
    for package in PACKAGES:
        for root, _dirs, files in os.walk(os.path.join(REPO, package)):
            for name in files:
                if not name.endswith(".py"):
                    continue
                rel = os.path.relpath(os.path.join(root, name), REPO)[:-3].split(os.sep)
                if rel[-1] == "__init__":
                    rel = rel[:-1]
                found[".".join(rel)] = os.path.join(root, name)
    return found


def imports(name, path, known):
    """The add-on modules ``name`` imports anywhere in its file (functions included)."""
    is_package = path.endswith("__init__.py")
    package = name if is_package else name.rpartition(".")[0]
    tree = ast.parse(open(path, encoding="utf-8").read(), path)
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                parts = package.split(".")
                base = parts[:len(parts) - (node.level - 1)] if node.level > 1 else parts
                prefix = ".".join(base + ([node.module] if node.module else []))
            else:
                prefix = node.module or ""
            for alias in node.names:
                full = f"{prefix}.{alias.name}"
                out.add(full if full in known else prefix)
        elif isinstance(node, ast.Import):
            for alias in node.names:
                out.add(alias.name)
    return {m for m in out if m in known and m != name}


def blender_imports(path):
    tree = ast.parse(open(path, encoding="utf-8").read(), path)
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(a.name.split(".")[0] for a in node.names)
        elif isinstance(node, ast.ImportFrom) and not node.level and node.module:
            names.add(node.module.split(".")[0])
    return names & BLENDER_MODULES


def cycles(graph):
    """Every cycle found by a depth-first search (as lists of module names)."""
    found, state, stack = [], {}, []

    def visit(node):
        state[node] = "open"
        stack.append(node)
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == "open":
                found.append(stack[stack.index(nxt):] + [nxt])
            elif nxt not in state:
                visit(nxt)
        stack.pop()
        state[node] = "done"

    for node in sorted(graph):
        if node not in state:
            visit(node)
    return found


@unittest.skipUnless(os.path.isdir(os.path.join(REPO, "operators")),
                     "needs the source tree (not the installed core package)")
class TestImports(unittest.TestCase):

    def test_no_import_cycles(self):
        known = modules()
        graph = {name: imports(name, path, known) for name, path in known.items()}
        self.assertGreater(len(graph), 30)
        self.assertEqual(cycles(graph), [])

    def test_the_checker_finds_a_cycle(self):
        self.assertEqual(cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}}), [["a", "b", "c", "a"]])
        self.assertEqual(cycles({"a": {"b"}, "b": set()}), [])

    def test_the_core_imports_nothing_of_blender(self):
        for name, path in modules().items():
            if name.startswith("morph_addon"):
                self.assertEqual(blender_imports(path), set(), name)

    def test_layers_point_one_way(self):
        known = modules()
        for name, path in known.items():
            deps = imports(name, path, known)
            if name.startswith("morph_addon"):
                self.assertFalse({d for d in deps if not d.startswith("morph_addon")}, name)
            if name.startswith("operators"):
                self.assertFalse({d for d in deps if d.startswith("panels")}, name)
