# SPDX-License-Identifier: GPL-3.0-or-later
"""The FFD package layout (issue 13): every ``ffd.X`` used in the repository exists, each
module names the docs/techniques.md section it implements, and no docstring carries a timing."""

import ast
import importlib
import inspect
import os
import pkgutil
import re
import unittest

from morph_addon import ffd

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
USERS = ("operators", "panels", "tests", "bench", "demo")

# "12 ms", "0.3 s", "3 seconds", "5x faster", "several times faster"
TIMING = re.compile(r"\b\d+(\.\d+)?\s*(ms|us|µs|s|sec|seconds?|milliseconds?)\b"
                    r"|\btimes (faster|slower)\b|\b\d+(\.\d+)?\s*x (faster|slower)\b",
                    re.IGNORECASE)


def _python_files():
    for top in USERS:
        for root, _dirs, files in os.walk(os.path.join(REPO, top)):
            for name in files:
                if name.endswith(".py"):
                    yield os.path.join(root, name)


def _used_names():
    """``X`` of every ``ffd.X`` in files that import the ffd module."""
    names = {}
    use = re.compile(r"(?<![\w.])ffd\.([A-Za-z_]\w*)")
    for path in _python_files():
        if os.path.abspath(path) == os.path.abspath(__file__):
            continue
        with open(path, encoding="utf-8") as fh:
            text = fh.read()
        if not re.search(r"import[^\n]*\bffd\b", text):
            continue
        for match in use.finditer(text):
            names.setdefault(match.group(1), path)
    names.pop("py", None)          # "ffd.py" in prose
    return names


def _modules():
    yield ffd
    for info in pkgutil.iter_modules(ffd.__path__):
        yield importlib.import_module(f"{ffd.__name__}.{info.name}")


def _docstrings(module):
    yield module.__name__, inspect.getdoc(module) or ""
    tree = ast.parse(inspect.getsource(module))
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.ClassDef, ast.AsyncFunctionDef)):
            yield f"{module.__name__}.{node.name}", ast.get_docstring(node) or ""
    for node in ast.walk(tree):                      # attribute docstrings, comments
        if isinstance(node, ast.Constant) and isinstance(node.value, str):
            yield f"{module.__name__} string", node.value


class TestPackage(unittest.TestCase):
    def test_is_a_package(self):
        self.assertTrue(hasattr(ffd, "__path__"))
        names = {info.name for info in pkgutil.iter_modules(ffd.__path__)}
        for name in ("volume", "binding", "continuity", "hierarchy", "drag", "degree",
                     "springs"):
            self.assertIn(name, names)

    def test_every_name_used_in_the_repository_exists(self):
        used = _used_names()
        self.assertIn("FFD", used)
        self.assertIn("MAX_DEGREE", used)
        for name, path in sorted(used.items()):
            with self.subTest(name=name, used_in=os.path.relpath(path, REPO)):
                self.assertTrue(hasattr(ffd, name), f"ffd.{name} is missing")

    def test_all_is_exported(self):
        for name in ffd.__all__:
            with self.subTest(name=name):
                self.assertTrue(hasattr(ffd, name))
        self.assertIn("binding_bytes", ffd.__all__)

    def test_modules_name_their_spec_section(self):
        for module in _modules():
            with self.subTest(module=module.__name__):
                self.assertRegex(inspect.getdoc(module) or "", r"techniques §5")

    def test_no_timings_in_docstrings(self):
        for module in _modules():
            for where, text in _docstrings(module):
                with self.subTest(where=where):
                    self.assertIsNone(TIMING.search(text), text[:200])
            source = inspect.getsource(module)
            for line in source.splitlines():
                if line.strip().startswith("#"):
                    with self.subTest(comment=line.strip()):
                        self.assertIsNone(TIMING.search(line))

    def test_imports_are_numpy_stdlib_or_relative(self):
        # the add-on's core: numpy only at run time, relative imports (the package is
        # bl_ext.<repo>.morph.morph_addon inside Blender); test_global_deform checks only
        # the top-level modules
        allowed = {"numpy", "math", "numbers"}
        for module in _modules():
            tree = ast.parse(inspect.getsource(module))
            for node in ast.walk(tree):
                if isinstance(node, ast.Import):
                    names = [alias.name.split(".")[0] for alias in node.names]
                elif isinstance(node, ast.ImportFrom) and not node.level:
                    names = [node.module.split(".")[0]]
                else:
                    continue
                for name in names:
                    with self.subTest(module=module.__name__, imports=name):
                        self.assertIn(name, allowed)

    def test_timing_pattern_can_fail(self):
        for text in ("best 12.5 ms", "runs in 3 s", "several times faster", "5x faster"):
            self.assertIsNotNone(TIMING.search(text), text)


if __name__ == "__main__":
    unittest.main()
