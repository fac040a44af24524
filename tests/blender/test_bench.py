# SPDX-License-Identifier: GPL-3.0-or-later
"""The benchmark runs (at a tiny size): it builds its scenes, measures Morph next to the
native modifiers and writes the Markdown table and JSON. Not a timed test: no figure is
checked, only that every requested row is there."""

import importlib.util
import json
import os
import sys
import tempfile
import unittest

from tests.blender.support import MorphTestCase

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def load_bench():
    spec = importlib.util.spec_from_file_location(
        "morph_bench", os.path.join(REPO, "bench", "bench.py"))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


class TestBenchmark(MorphTestCase):

    def test_tiny_run_writes_the_table(self):
        bench = load_bench()
        out = tempfile.mkdtemp()
        argv = sys.argv
        sys.argv = ["bench.py", "--", "--sizes", "1", "--rounds", "1", "--frames", "2",
                    "--only", "twist,idle,ffd 4x4x4", "--out", out]
        try:
            bench.main()
        finally:
            sys.argv = argv
        with open(os.path.join(out, "benchmarks.md"), encoding="utf-8") as f:
            table = f.read()
        for row in ("Twist", "Idle frame change", "FFD 4x4x4, keyframed control points"):
            self.assertIn(row, table)
        with open(os.path.join(out, "benchmarks.json"), encoding="utf-8") as f:
            data = json.load(f)
        cases = {r["case"] for r in data["rows"]}
        self.assertLessEqual({"Twist", "FFD 4x4x4, keyframed control points",
                              "Idle frame change, 5-deformer stack"}, cases)
        for r in data["rows"]:
            self.assertGreater(r["morph_ms"], 0.0)
            self.assertGreater(r["native_ms"], 0.0)
            self.assertIsNone(r["target"], "the issue's targets start at 262k vertices")


if __name__ == "__main__":
    unittest.main()
