# SPDX-License-Identifier: GPL-3.0-or-later
"""The benchmark runs (at a tiny size): it builds its scenes (grids, the closed sphere,
lattices with every point keyframed, the 2D grid and polyline deformers), measures Morph
next to the native modifiers in alternating rounds and writes the Markdown table and JSON.
Not a timed test: no figure is checked, only that every requested row is there with its
spread, and that the closed sphere it builds is closed."""

import importlib.util
import json
import os
import sys
import tempfile
import unittest

import numpy as np

from tests.blender.support import MorphTestCase

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def load_bench():
    spec = importlib.util.spec_from_file_location(
        "morph_bench", os.path.join(REPO, "bench", "bench.py"))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


ROWS = ("Twist", "Idle frame change, 5-deformer stack",
        "FFD 4x4x4, all 64 points keyframed, grid",
        "FFD 4x4x4, all 64 points keyframed, closed sphere",
        "FFD 8x8x8, all points keyframed", "2D grid, all points keyframed",
        "Polyline, all points keyframed")


class TestBenchmark(MorphTestCase):

    def test_tiny_run_writes_the_table(self):
        bench = load_bench()
        out = tempfile.mkdtemp()
        argv = sys.argv
        sys.argv = ["bench.py", "--", "--sizes", "1", "--rounds", "2", "--frames", "2",
                    "--only", "twist,idle,ffd 4x4x4,ffd 8x8x8,2d grid,polyline", "--out", out,
                    "--baseline", os.path.join(out, "none.json")]
        try:
            bench.main()
        finally:
            sys.argv = argv
        with open(os.path.join(out, "benchmarks.md"), encoding="utf-8") as f:
            table = f.read()
        for row in ROWS:
            self.assertIn(f"| {row} |", table)
        self.assertIn("free cores", table)
        with open(os.path.join(out, "benchmarks.json"), encoding="utf-8") as f:
            data = json.load(f)
        rows = {r["case"]: r for r in data["rows"]}
        self.assertLessEqual(set(ROWS), set(rows))
        for r in data["rows"]:
            self.assertEqual(len(r["morph_rounds_ms"]), 2)
            self.assertEqual(len(r["native_rounds_ms"]), 2)
            self.assertEqual(len(r["floor_rounds_ms"]), 2)
            self.assertGreater(r["floor_ms"], 0.0)
            self.assertGreater(r["morph_ms"], 0.0)
            self.assertGreater(r["native_ms"], 0.0)
            self.assertLessEqual(r["ratio_min"], r["ratio"])
            self.assertLessEqual(r["ratio"], r["ratio_max"])
            self.assertIsNone(r["target"], "the issue's targets start at 262k vertices")
        macs = rows["FFD 8x8x8, all points keyframed"]
        self.assertEqual(macs["points"], 512)
        self.assertGreater(macs["gemm_macs_per_s"], 0.0)
        self.assertGreater(macs["macs_fraction"], 0.0)
        self.assertIsNone(rows["2D grid, all points keyframed"]["baseline_ms"])
        self.assertGreater(rows["Polyline, all points keyframed"]["ns_per_vertex"], 0.0)
        self.assertIn("load", data)
        for r in data["rows"]:
            split = r["morph_split"]
            self.assertGreater(split["frame_ms"], 0.0)
            self.assertGreaterEqual(split["frame_ms"] + 1e-6, split["deformers_ms"])
            # the numpy core's calls are part of the deformers' time
            self.assertGreaterEqual(split["deformers_ms"] + 1e-6, split["core_ms"])
        self.assertGreater(rows["Twist"]["morph_split"]["core_ms"], 0.0)
        # --render re-writes the table from the JSON, without measuring
        again = tempfile.mkdtemp()
        sys.argv = ["bench.py", "--", "--render", os.path.join(out, "benchmarks.json"),
                    "--out", again]
        try:
            bench.main()
        finally:
            sys.argv = argv
        with open(os.path.join(again, "benchmarks.md"), encoding="utf-8") as f:
            self.assertEqual(f.read(), table)
        # --also: earlier runs' values beside this run's, the target on their median
        earlier = bench.run_summary(data)
        for r in earlier["rows"]:
            r["target"] = {"ratio": 1.0, "cost": 0.5, "macs": 0.5}.get(r["kind"])
            if r["value"] is not None:
                r["value"] *= 3.0
        combined = data | {"earlier_runs": [earlier, earlier], "started_utc": "now"}
        for r in combined["rows"]:
            if r["case"] == "Twist":
                r.update(target=1.0, value=0.5, size_k=262)
        combined["sizes"] = [1, 262]
        again = tempfile.mkdtemp()
        bench.render(combined, again)
        with open(os.path.join(again, "benchmarks.md"), encoding="utf-8") as f:
            md = f.read()
        self.assertIn("Across runs: this run and 2 earlier ones given with `--also`", md)
        twist = [line for line in md.splitlines() if line.startswith("| Twist |")
                 and "/" in line.split("|")[3]]
        self.assertEqual(len(twist), 1, md)
        tw = [r for r in earlier["rows"] if r["case"] == "Twist"][0]["value"]
        # three runs: the earlier two (3x the first run's value each) and 0.5 now
        self.assertIn(f"| {tw:.2f} / {tw:.2f} / 0.50 | {tw:.3f} |", twist[0])
        self.assertEqual(("met" if tw <= 1.0 else "**not met**"),
                         twist[0].rsplit(": ", 1)[1].strip(" |"))
        rows_combined = bench.across_runs(combined["earlier_runs"]
                                          + [bench.run_summary(combined)])
        self.assertTrue(all(len(c[3]) == 3 for c in rows_combined))
        self.assertEqual(bench.across_runs([earlier]), [], "one run: nothing to combine")
        # a row missing its target is explained from its split
        twist = dict(rows["Twist"], met=False, size_k=262)
        notes = bench.limits_notes([twist], {262: 1.0})
        self.assertEqual(len(notes), 1)
        self.assertIn("deformers", notes[0])
        self.assertIn("output floor", notes[0])
        self.assertIn("measured in this row's rounds", notes[0])
        self.assertIn(f"{twist['floor_ms']:.2f} ms", notes[0])
        # a row without its own floor (an older JSON) falls back to the one measured once
        older = {k: v for k, v in twist.items() if not k.startswith("floor")}
        self.assertIn("measured once", bench.limits_notes([older], {262: 1.0})[0])
        self.assertIn("numpy core's calls", notes[0])
        # and, for the global deformations, numpy's time for one pass over the rows
        twist["pass_ms"] = passes = bench.pass_ms(3000, runs=2)
        self.assertEqual(set(passes), {"column", "contiguous", "copy"})
        self.assertTrue(all(v > 0.0 for v in passes.values()))
        notes = bench.limits_notes([twist], {262: 1.0})
        self.assertIn("strided column passes", notes[0])
        # the least a frame can cost (the floor and one copy of the points) against the target
        # (1.2 x native), when the floor alone is below it; above it the floor says it all
        for floor in (0.5, 1.19, 2.0):
            row = dict(twist, floor_ms=floor * twist["native_ms"])
            note = bench.limits_notes([row], {262: 1.0})[0]
            least = row["floor_ms"] + passes["copy"]
            below = floor <= 1.2
            self.assertEqual(f"is {least:.2f} ms" in note, below, note)
            self.assertEqual("below the floor of the output route" in note, not below, note)
            if below:
                reach = least > 1.2 * row["native_ms"]
                self.assertEqual("out of reach on this route" in note, reach, note)
                self.assertEqual("not out of reach by this measure" in note, not reach, note)
        # out of reach when the floor and the copy pass the target, not when they are below
        least = twist["floor_ms"] + passes["copy"]
        for native, out in ((0.9 * least, True), (10.0 * least, False)):
            sentence = bench.least_cost(twist["floor_ms"], passes["copy"], native, 1.0, 5.0)
            self.assertEqual("out of reach on this route" in sentence, out, sentence)
        # an FFD 4x4x4 row missing its target carries a profile of the core's sum
        ffd = dict(rows["FFD 4x4x4, all 64 points keyframed, grid"], met=False, size_k=262)
        ffd["kernel_profile"] = profile = bench.ffd_kernel_profile(3000, runs=2)
        self.assertEqual(profile["products_macs_per_vertex"], 192)
        # (the binding keeps the outer products of two axes: 16 fewer per frame)
        self.assertTrue(profile["paired"])
        self.assertEqual(profile["macs_per_vertex"], 204)
        for key in ("deform", "deform_1", "products_1", "products_gmacs"):
            self.assertGreater(profile[key], 0.0)
        notes = bench.limits_notes([ffd], {262: 1.0})
        self.assertIn("matrix products (192 of its 204 multiply-adds", notes[0])
        self.assertIn("the binding keeps the outer products", notes[0])

    def test_closed_sphere_is_closed(self):
        bench = load_bench()
        co, starts, loops = bench.sphere_arrays(1000)
        sizes = np.diff(np.append(starts, len(loops)))
        self.assertTrue(set(sizes.tolist()) <= {3, 4})
        self.assertTrue(np.allclose(np.linalg.norm(co, axis=1), 1.0, atol=1e-6))
        # every directed edge appears once and its reverse once: closed and oriented
        edges = []
        for start, size in zip(starts, sizes):
            face = loops[start:start + size]
            edges += [(int(face[i]), int(face[(i + 1) % size])) for i in range(size)]
        directed = set(edges)
        self.assertEqual(len(directed), len(edges))
        self.assertTrue(all((b, a) in directed for a, b in edges))
        v, e, f = len(co), len(edges) // 2, len(starts)
        self.assertEqual(v - e + f, 2, "genus 0")
        obj = bench.closed_sphere(1000, "Closed")
        self.assertEqual(len(obj.data.vertices), len(co))


if __name__ == "__main__":
    unittest.main()
