# SPDX-License-Identifier: GPL-3.0-or-later
"""Tests of morph_addon.global_deform (techniques §4) and of package hygiene."""

import ast
import importlib.util
import inspect
import math
import os
import pathlib
import sys
import unittest
import warnings
from unittest import mock

import numpy as np

import morph_addon
from morph_addon import expr, global_deform as gd, warp

PACKAGE_DIR = pathlib.Path(morph_addon.__file__).resolve().parent
HALF_PI = math.pi / 2
TWO_OVER_PI = 2 / math.pi


def _random_points(n=50, seed=0, dtype=np.float64):
    rng = np.random.default_rng(seed)
    return (rng.uniform(-2.0, 2.0, size=(n, 3))).astype(dtype)


class CommonBehaviour:
    """Mixin: properties every deformer must have. Subclasses set ``call(co)``."""

    def call(self, co):  # pragma: no cover - overridden
        raise NotImplementedError

    def test_input_not_mutated_and_new_array(self):
        co = _random_points()
        before = co.copy()
        out = self.call(co)
        np.testing.assert_array_equal(co, before)
        self.assertFalse(np.shares_memory(out, co))
        self.assertEqual(out.shape, co.shape)

    def test_float32_in_float32_out(self):
        co = _random_points(dtype=np.float32)
        out = self.call(co)
        self.assertEqual(out.dtype, np.float32)
        ref = self.call(co.astype(np.float64))
        np.testing.assert_allclose(out, ref, rtol=1e-5, atol=1e-5)

    def test_integer_in_float64_out(self):
        co = np.array([[1, 2, 0], [3, -1, 1], [0, 0, 2]], dtype=np.int32)
        out = self.call(co)
        self.assertEqual(out.dtype, np.float64)
        np.testing.assert_allclose(out, self.call(co.astype(np.float64)))

    def test_bad_coordinates(self):
        for bad in (
            np.zeros(3),
            np.zeros((4, 2)),
            np.zeros((4, 4)),
            np.zeros((2, 3, 1)),
            np.array([[0.0, np.nan, 1.0], [0, 0, 2]]),
            np.array([[0.0, np.inf, 1.0], [0, 0, 2]]),
            np.zeros((2, 3), dtype=complex),
            np.zeros((2, 3), dtype=bool),
            [["a", "b", "c"]],
            None,
            [[1, 2, 3], [4, 5]],
        ):
            with self.subTest(bad=bad):
                with self.assertRaises(ValueError):
                    self.call(bad)


# ------------------------------------------------------------------------------------ taper

class TestTaper(CommonBehaviour, unittest.TestCase):
    def call(self, co):
        return gd.taper(co)

    def test_column_hand_values(self):
        # z = 0, 1, 2 -> s = (2 - z) / 2 = 1, 0.5, 0
        co = np.array([[1.0, 1.0, 0.0], [1.0, 1.0, 1.0], [1.0, 1.0, 2.0]])
        np.testing.assert_array_equal(
            gd.taper(co), [[1.0, 1.0, 0.0], [0.5, 0.5, 1.0], [0.0, 0.0, 2.0]]
        )

    def test_defaults_are_exactly_the_seed_formula(self):
        co = _random_points(200, seed=3)
        z = co[:, 2]
        s = (z.max() - z) / (z.max() - z.min())
        expected = np.column_stack((s * co[:, 0], s * co[:, 1], z))
        np.testing.assert_array_equal(gd.taper(co), expected)

    def test_start_end_scales(self):
        # z in [0, 4]; at z = 1: s = 2 + (1 - 2) * 1/4 = 1.75
        co = np.array([[0.0, 0.0, 0.0], [2.0, -1.0, 1.0], [1.0, 1.0, 4.0]])
        out = gd.taper(co, start_scale=2.0, end_scale=1.0)
        np.testing.assert_allclose(out, [[0.0, 0.0, 0.0], [3.5, -1.75, 1.0], [1.0, 1.0, 4.0]])

    def test_other_axis(self):
        # axis 0: x from 0 to 10, y and z scaled by (10 - x) / 10
        co = np.array([[0.0, 2.0, 2.0], [5.0, 2.0, -4.0], [10.0, 2.0, 2.0]])
        np.testing.assert_allclose(
            gd.taper(co, axis=0), [[0.0, 2.0, 2.0], [5.0, 1.0, -2.0], [10.0, 0.0, 0.0]]
        )
        # axis 1: y from -1 to 1, x and z scaled by (1 - y) / 2
        co = np.array([[4.0, -1.0, 4.0], [4.0, 0.0, 4.0], [4.0, 1.0, 4.0]])
        np.testing.assert_allclose(
            gd.taper(co, axis=1), [[4.0, -1.0, 4.0], [2.0, 0.0, 2.0], [0.0, 1.0, 0.0]]
        )

    def test_limits_clamp(self):
        # limits (1, 3): z = 0 -> clamped to 1 -> s = 1; z = 2 -> 0.5; z = 4 -> clamped -> 0
        co = np.array([[1.0, 1.0, 0.0], [1.0, 1.0, 2.0], [1.0, 1.0, 4.0]])
        np.testing.assert_allclose(
            gd.taper(co, limits=(1.0, 3.0)), [[1.0, 1.0, 0.0], [0.5, 0.5, 2.0], [0.0, 0.0, 4.0]]
        )

    def test_unit_scales_are_identity(self):
        co = _random_points(seed=5)
        np.testing.assert_array_equal(gd.taper(co, start_scale=1.0, end_scale=1.0), co)

    def test_empty(self):
        for dtype in (np.float32, np.float64):
            out = gd.taper(np.zeros((0, 3), dtype=dtype))
            self.assertEqual(out.shape, (0, 3))
            self.assertEqual(out.dtype, dtype)

    def test_degenerate_extent(self):
        with self.assertRaisesRegex(ValueError, r"^taper: degenerate extent along axis 2 \(all coordinates equal\)"):
            gd.taper(np.array([[0.0, 1.0, 2.0], [1.0, 0.0, 2.0]]))
        with self.assertRaisesRegex(ValueError, r"^taper: degenerate extent along axis 2"):
            gd.taper(np.array([[0.0, 1.0, 1.0], [1.0, 0.0, 1.0 + 1e-14]]))
        with self.assertRaisesRegex(ValueError, r"^taper: degenerate extent along axis 0"):
            gd.taper(np.array([[3.0, 1.0, 2.0]]), axis=0)

    def test_bad_limits_and_parameters(self):
        co = _random_points()
        for limits in ((1.0, 1.0), (2.0, 1.0), (0.0, np.nan), (0.0, np.inf), (1.0,), (0, 1, 2), "ab"):
            with self.subTest(limits=limits):
                with self.assertRaisesRegex(ValueError, r"^taper: limits"):
                    gd.taper(co, limits=limits)
        for kwargs in ({"start_scale": np.nan}, {"end_scale": np.inf}, {"start_scale": "1"},
                       {"end_scale": None}, {"start_scale": True}):
            with self.subTest(kwargs=kwargs):
                with self.assertRaisesRegex(ValueError, r"^taper: "):
                    gd.taper(co, **kwargs)

    def test_bad_axis(self):
        co = _random_points()
        for axis in (3, -1, 1.0, True, "z", None):
            with self.subTest(axis=axis):
                with self.assertRaisesRegex(ValueError, r"^taper: axis must be 0, 1 or 2"):
                    gd.taper(co, axis=axis)


# ------------------------------------------------------------------------------------ twist

class TestTwist(CommonBehaviour, unittest.TestCase):
    def call(self, co):
        return gd.twist(co, 0.7)

    def test_hand_values_axis_z(self):
        # theta = pi/4 * 2 = pi/2: (1, 0) -> (0, 1)
        out = gd.twist(np.array([[1.0, 0.0, 2.0]]), math.pi / 4)
        np.testing.assert_allclose(out, [[0.0, 1.0, 2.0]], atol=1e-15)
        # theta = pi/2: x' = 1*0 - 1*1 = -1, y' = 1*1 + 1*0 = 1
        out = gd.twist(np.array([[1.0, 1.0, 1.0]]), HALF_PI)
        np.testing.assert_allclose(out, [[-1.0, 1.0, 1.0]], atol=1e-15)
        # theta = 0.5 * 2 = 1 rad: x' = 2 cos 1 - 3 sin 1, y' = 2 sin 1 + 3 cos 1
        out = gd.twist(np.array([[2.0, 3.0, 2.0]]), 0.5)
        c, s = math.cos(1.0), math.sin(1.0)
        np.testing.assert_allclose(out, [[2 * c - 3 * s, 2 * s + 3 * c, 2.0]], rtol=1e-15)

    def test_other_axes_right_handed(self):
        # axis 0 rotates (y, z): theta = pi/2 at x = 1 -> y axis goes to z
        out = gd.twist(np.array([[1.0, 1.0, 0.0]]), HALF_PI, axis=0)
        np.testing.assert_allclose(out, [[1.0, 0.0, 1.0]], atol=1e-15)
        # axis 1 rotates (z, x): theta = pi/2 at y = 1 -> x axis goes to -z
        out = gd.twist(np.array([[1.0, 1.0, 0.0]]), HALF_PI, axis=1)
        np.testing.assert_allclose(out, [[0.0, 1.0, -1.0]], atol=1e-15)

    def test_limits(self):
        co = np.array([[1.0, 0.0, 2.0], [1.0, 0.0, -1.0], [1.0, 0.0, 0.5]])
        out = gd.twist(co, HALF_PI, limits=(0.0, 1.0))
        # z=2 clamps to 1 -> pi/2; z=-1 clamps to 0 -> unchanged; z=0.5 -> pi/4
        r = math.sqrt(0.5)
        np.testing.assert_allclose(out, [[0.0, 1.0, 2.0], [1.0, 0.0, -1.0], [r, r, 0.5]], atol=1e-15)
        out = gd.twist(co, HALF_PI, limits=(-np.inf, 1.0))
        np.testing.assert_allclose(out[1], [0.0, -1.0, -1.0], atol=1e-15)

    def test_zero_is_identity(self):
        co = _random_points(seed=7)
        np.testing.assert_array_equal(gd.twist(co, 0.0), co)
        np.testing.assert_array_equal(gd.twist(co, 0, axis=0), co)

    def test_preserves_distance_to_axis_and_axis_coordinate(self):
        co = _random_points(seed=8)
        for axis in range(3):
            out = gd.twist(co, 1.3, axis=axis)
            np.testing.assert_array_equal(out[:, axis], co[:, axis])
            np.testing.assert_allclose(np.linalg.norm(out, axis=1), np.linalg.norm(co, axis=1))

    def test_empty(self):
        self.assertEqual(gd.twist(np.zeros((0, 3)), 1.0).shape, (0, 3))

    def test_bad_parameters(self):
        co = _random_points()
        for k in (np.nan, np.inf, "1", None, [1.0, 2.0]):
            with self.subTest(k=k):
                with self.assertRaisesRegex(ValueError, r"^twist: k"):
                    gd.twist(co, k)
        for axis in (3, -1, 2.0):
            with self.assertRaisesRegex(ValueError, r"^twist: axis"):
                gd.twist(co, 1.0, axis=axis)
        for limits in ((1.0, 0.0), (np.nan, 1.0), (1.0,)):
            with self.assertRaisesRegex(ValueError, r"^twist: limits"):
                gd.twist(co, 1.0, limits=limits)


# ------------------------------------------------------------------------------------- bend

def _barr_reference(co, k, center=0.0, limits=None, axis=2, direction=0):
    """The brief's formula, literally (only valid for k != 0)."""
    co = np.asarray(co, dtype=np.float64)
    y, z = co[:, axis], co[:, direction]
    y_hat = y if limits is None else np.clip(y, *limits)
    theta = k * (y_hat - center)
    out = co.copy()
    out[:, axis] = -np.sin(theta) * (z - 1 / k) + center + np.cos(theta) * (y - y_hat)
    out[:, direction] = np.cos(theta) * (z - 1 / k) + 1 / k + np.sin(theta) * (y - y_hat)
    return out


class TestBend(CommonBehaviour, unittest.TestCase):
    def call(self, co):
        return gd.bend(co, 0.8, center=0.2, limits=(-1.0, 1.0))

    def test_spine_points_hand_values(self):
        k = HALF_PI  # radius 2/pi
        # y = 1: theta = pi/2: Y = sin/k = 2/pi, Z = (1 - cos)/k = 2/pi
        out = gd.bend(np.array([[0.0, 0.0, 1.0]]), k)
        np.testing.assert_allclose(out, [[TWO_OVER_PI, 0.0, TWO_OVER_PI]], atol=1e-15)
        # y = 2: theta = pi: Y = 0, Z = 2/k = 4/pi (folded back)
        out = gd.bend(np.array([[0.0, 0.0, 2.0]]), k)
        np.testing.assert_allclose(out, [[2 * TWO_OVER_PI, 0.0, 0.0]], atol=1e-15)

    def test_off_spine_point(self):
        # z(direction) = 0.5, y = 1: Y = -(0.5 - 2/pi), Z = 0 * (...) + 2/pi; third coord kept
        out = gd.bend(np.array([[0.5, 7.0, 1.0]]), HALF_PI)
        np.testing.assert_allclose(out, [[TWO_OVER_PI, 7.0, TWO_OVER_PI - 0.5]], atol=1e-15)

    def test_limits_continue_along_tangent(self):
        co = np.array([[0.0, 0.0, 2.0], [0.0, 0.0, -1.0]])
        out = gd.bend(co, HALF_PI, limits=(0.0, 1.0))
        # y = 2 beyond ymax = 1: theta = pi/2, y - y_hat = 1:
        # Y = 2/pi + cos(pi/2) * 1 = 2/pi, Z = 2/pi + sin(pi/2) * 1 = 2/pi + 1
        np.testing.assert_allclose(out[0], [TWO_OVER_PI + 1.0, 0.0, TWO_OVER_PI], atol=1e-15)
        # y = -1 below ymin = 0: theta = 0, unchanged (exactly)
        np.testing.assert_array_equal(out[1], [0.0, 0.0, -1.0])

    def test_center(self):
        co = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 2.0]])
        out = gd.bend(co, HALF_PI, center=1.0)
        np.testing.assert_array_equal(out[0], [0.0, 0.0, 1.0])  # the centre does not move
        np.testing.assert_allclose(out[1], [TWO_OVER_PI, 0.0, 1.0 + TWO_OVER_PI], atol=1e-15)

    def test_other_axis_and_direction(self):
        # spine y (axis 1), bend toward +z (direction 2), x kept
        out = gd.bend(np.array([[5.0, 1.0, 0.0]]), HALF_PI, axis=1, direction=2)
        np.testing.assert_allclose(out, [[5.0, TWO_OVER_PI, TWO_OVER_PI]], atol=1e-15)

    def test_matches_barr_formula(self):
        co = _random_points(100, seed=11)
        for kwargs in ({"k": 0.7}, {"k": -1.9, "center": 0.3},
                       {"k": 0.7, "center": 0.3, "limits": (-0.5, 1.2)},
                       {"k": 2.5, "limits": (-1.0, 0.5), "axis": 0, "direction": 1}):
            with self.subTest(**kwargs):
                np.testing.assert_allclose(gd.bend(co, **kwargs), _barr_reference(co, **kwargs),
                                           rtol=1e-12, atol=1e-12)

    def test_negative_k_bends_the_other_way(self):
        co = _random_points(seed=12)
        mirror = co * np.array([-1.0, 1.0, 1.0])
        np.testing.assert_allclose(gd.bend(co, -1.1), gd.bend(mirror, 1.1) * [-1.0, 1.0, 1.0],
                                   atol=1e-14)
        # positive k: a spine point moves toward +direction
        self.assertGreater(gd.bend(np.array([[0.0, 0.0, 1.0]]), 0.5)[0, 0], 0.0)

    def test_spine_lies_on_circle_and_keeps_arc_length(self):
        k = 1.3
        y = np.linspace(-1.0, 1.0, 201)
        co = np.column_stack((np.zeros_like(y), np.zeros_like(y), y))
        out = gd.bend(co, k)
        radius = np.hypot(out[:, 2] - 0.0, out[:, 0] - 1 / k)
        np.testing.assert_allclose(radius, 1 / k, rtol=1e-12)
        chord = np.linalg.norm(np.diff(out, axis=0), axis=1)
        step = y[1] - y[0]
        np.testing.assert_allclose(chord, 2 / k * math.sin(k * step / 2), rtol=1e-9)

    def test_zero_is_exact_identity(self):
        co = _random_points(seed=13)
        np.testing.assert_array_equal(gd.bend(co, 0.0), co)
        np.testing.assert_array_equal(gd.bend(co, 0, center=0.3, limits=(-1.0, 0.5)), co)

    def test_small_k_is_stable(self):
        # spine point y = 1: Z = (1 - cos k)/k = k/2 - k^3/24 + ..., Y = sin(k)/k ~ 1 - k^2/6
        for k in (1e-9, 1e-30, 1e-300):
            with self.subTest(k=k):
                out = gd.bend(np.array([[0.0, 0.0, 1.0], [0.25, 0.0, -0.5]]), k)
                self.assertTrue(np.isfinite(out).all())
                np.testing.assert_allclose(out[0, 0], k / 2, rtol=1e-12)
                np.testing.assert_allclose(out[0, 2], 1.0, rtol=1e-15)
                np.testing.assert_allclose(out[1], [0.25, 0.0, -0.5], rtol=1e-8)

    def test_bad_parameters(self):
        co = _random_points()
        with self.assertRaisesRegex(ValueError, r"^bend: direction must differ from axis"):
            gd.bend(co, 1.0, axis=1, direction=1)
        with self.assertRaisesRegex(ValueError, r"^bend: direction must be 0, 1 or 2"):
            gd.bend(co, 1.0, direction=3)
        with self.assertRaisesRegex(ValueError, r"^bend: axis must be 0, 1 or 2"):
            gd.bend(co, 1.0, axis=-1)
        for kwargs in ({"k": np.nan}, {"k": 1.0, "center": np.inf}, {"k": "x"},
                       {"k": 1.0, "limits": (2.0, 1.0)}, {"k": 1.0, "limits": (np.nan, 1.0)}):
            with self.subTest(kwargs=kwargs):
                with self.assertRaisesRegex(ValueError, r"^bend: "):
                    gd.bend(co, **kwargs)


# ----------------------------------------------------------------------------- matrix field

class TestMatrixField(CommonBehaviour, unittest.TestCase):
    def call(self, co):
        return gd.matrix_field(co, lambda p: np.diag([2.0, 1.0, 0.5]))

    def test_constant_matrix(self):
        rot = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
        out = gd.matrix_field(np.array([[1.0, 2.0, 3.0], [0.0, 0.0, 1.0]]), lambda p: rot)
        np.testing.assert_array_equal(out, [[-2.0, 1.0, 3.0], [0.0, 0.0, 1.0]])

    def test_per_point_matrices(self):
        def fn(p):
            m = np.zeros((p.shape[0], 3, 3))
            m[:, 0, 0] = p[:, 0]  # x' = x * x
            m[:, 1, 1] = 1.0
            m[:, 2, 0] = 1.0  # z' = x + z
            m[:, 2, 2] = 1.0
            return m

        out = gd.matrix_field(np.array([[2.0, 3.0, 4.0], [-1.0, 5.0, 0.0]]), fn)
        np.testing.assert_array_equal(out, [[4.0, 3.0, 6.0], [1.0, 5.0, -1.0]])

    def test_user_expressions_reproduce_twist_and_taper(self):
        co = _random_points(seed=21)
        m = expr.compile_matrix(["cos(0.5*z)", "-sin(0.5*z)", "0",
                                 "sin(0.5*z)", "cos(0.5*z)", "0",
                                 "0", "0", "1"])
        np.testing.assert_allclose(gd.matrix_field(co, m), gd.twist(co, 0.5), atol=1e-14)
        zmin, zmax = float(co[:, 2].min()), float(co[:, 2].max())
        s = f"(({zmax!r}) - z) / (({zmax!r}) - ({zmin!r}))"
        m = expr.compile_matrix([s, "0", "0", "0", s, "0", "0", "0", "1"])
        np.testing.assert_allclose(gd.matrix_field(co, m), gd.taper(co), atol=1e-14)

    def test_empty(self):
        out = gd.matrix_field(np.zeros((0, 3), np.float32), lambda p: np.zeros((0, 3, 3)))
        self.assertEqual((out.shape, out.dtype), ((0, 3), np.float32))

    def test_fn_gets_read_only_coordinates(self):
        co = _random_points()
        before = co.copy()

        def vandal(p):
            p[:] = 0.0
            return np.eye(3)

        with self.assertRaises(ValueError):
            gd.matrix_field(co, vandal)
        np.testing.assert_array_equal(co, before)

    def test_bad_matrices(self):
        co = _random_points(4)
        for result in (np.eye(2), np.zeros((3, 3, 3)), np.zeros((4, 3)), np.full((3, 3), np.nan),
                       np.full((4, 3, 3), np.inf), np.eye(3, dtype=complex), "abc", None,
                       np.eye(3, dtype=bool), [[1, 2], [3]]):
            with self.subTest(result=result):
                with self.assertRaisesRegex(ValueError, r"^matrix_field: "):
                    gd.matrix_field(co, lambda p, r=result: r)

    def test_fn_errors_wrapped(self):
        co = _random_points(4)

        def boom(p):
            return 1 / 0

        with self.assertRaisesRegex(ValueError, r"^matrix_field: fn raised ZeroDivisionError"):
            gd.matrix_field(co, boom)

        def picky(p):
            raise ValueError("picky: no")

        with self.assertRaisesRegex(ValueError, r"^picky: no$"):
            gd.matrix_field(co, picky)
        with self.assertRaisesRegex(ValueError, r"^matrix_field: fn must be callable"):
            gd.matrix_field(co, np.eye(3))


# --------------------------------------------------------------------------------- package

class TestPackage(unittest.TestCase):
    FORBIDDEN = {"bpy", "mathutils", "bmesh", "scipy"}
    ALLOWED_TOP_LEVEL = {"numpy", "ast", "functools", "math", "numbers", "heapq",
                         "os", "threading", "concurrent"}   # parallel.py: a thread pool

    def _modules(self):
        files = sorted(PACKAGE_DIR.glob("*.py"))
        self.assertGreaterEqual(len(files), 5)
        return files

    def test_imports_are_numpy_stdlib_or_relative(self):
        for path in self._modules():
            tree = ast.parse(path.read_text(encoding="utf-8"))
            for node in ast.walk(tree):
                if isinstance(node, ast.Import):
                    names = [alias.name.split(".")[0] for alias in node.names]
                elif isinstance(node, ast.ImportFrom):
                    if node.level:
                        continue
                    names = [node.module.split(".")[0]]
                else:
                    continue
                for name in names:
                    with self.subTest(file=path.name, module=name):
                        self.assertNotIn(name, self.FORBIDDEN)
                        self.assertIn(name, self.ALLOWED_TOP_LEVEL)

    def test_importable_under_another_package_name(self):
        # Inside Blender the package is bl_ext.<repo>.morph.morph_addon: relative imports only.
        name = "zz_alias_pkg_for_test"
        spec = importlib.util.spec_from_file_location(
            name, PACKAGE_DIR / "__init__.py", submodule_search_locations=[str(PACKAGE_DIR)]
        )
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module
        try:
            spec.loader.exec_module(module)
            self.assertEqual(module.global_deform.__name__, f"{name}.global_deform")
            self.assertIsNot(module.warp, warp)
            out = module.global_deform.twist(np.array([[1.0, 0.0, 2.0]]), math.pi / 4)
            np.testing.assert_allclose(out, [[0.0, 1.0, 2.0]], atol=1e-15)
        finally:
            for key in [k for k in sys.modules if k == name or k.startswith(name + ".")]:
                del sys.modules[key]

    def test_all_and_docstrings(self):
        self.assertEqual(sorted(morph_addon.__all__),
                         ["blend_space", "expr", "ffd", "global_deform", "grid2d", "morphing",
                          "polyline", "warp"])
        public = {
            morph_addon.ffd: ["local_coords", "lattice_points", "bernstein", "deform",
                              "derivative", "FFD", "enforce_continuity", "continuity_jump",
                              "deform_hierarchy", "drag_points", "resample",
                              "simulate_springs"],
            gd: ["taper", "twist", "bend", "matrix_field"],
            warp: ["falloff", "pull_weights", "hop_distance", "edge_length_distance",
                   "euclidean_distance", "mean_edge_length", "distance", "pull"],
            expr: ["compile_expression", "compile_matrix"],
            morph_addon.grid2d: ["GridBinding", "rest_grid", "bind", "deform"],
            morph_addon.polyline: ["PolylineBinding", "boundary_slopes", "bind", "deform"],
            morph_addon.morphing: ["edges", "boundary_edge_count", "nonmanifold_edge_count",
                                "nonmanifold_vertex_count", "connected_components",
                                "euler_characteristic", "genus", "validate_closed_genus0",
                                "same_topology", "interpolate_same", "kernel_point",
                                "is_star_shaped", "sphere_directions", "ray_mesh_hits",
                                "star_targets", "star_morph", "principal_axis",
                                "axial_targets", "axial_morph", "correspond", "morph",
                                "triangle_areas", "sample_surface", "point_mesh_distance",
                                "surface_distance", "sphere_map", "fold_overs",
                                "area_ratios", "align_features", "common_topology",
                                "sphere_targets", "sphere_morph"],
            morph_addon.blend_space: ["triangulate", "weights", "weights_1d", "mix",
                                      "default_layout", "is_collinear"],
        }
        for module, names in public.items():
            for name in names:
                with self.subTest(function=name):
                    self.assertIn(name, module.__all__)
                    doc = inspect.getdoc(getattr(module, name)) or ""
                    self.assertRegex(doc, r"techniques §[0-9]")


if __name__ == "__main__":
    unittest.main()


# ------------------------------------------------------------- blocks, runs and threads

class TestFastPaths(unittest.TestCase):
    """The blocked / threaded evaluation and the once-per-run trigonometry give the same
    results as the plain formulas, on inputs large enough to take those paths."""

    def setUp(self):
        self._env = os.environ.get("MORPH_THREADS")

    def tearDown(self):
        if self._env is None:
            os.environ.pop("MORPH_THREADS", None)
        else:
            os.environ["MORPH_THREADS"] = self._env

    @staticmethod
    def rows_grid(side=400, dtype=np.float32):
        # rows of equal z (as a grid stood up): few runs of the axis coordinate
        u = np.linspace(-1.0, 1.0, side)
        x, z = np.meshgrid(u, u)
        return np.stack((x.ravel(), 0.3 * x.ravel() ** 2, z.ravel()), 1).astype(dtype)

    @staticmethod
    def reference_twist(co, k, axis=2, limits=None):
        p = co.astype(np.float64)
        a, b = (axis + 1) % 3, (axis + 2) % 3
        z = p[:, axis] if limits is None else np.clip(p[:, axis], *limits)
        c, s = np.cos(k * z), np.sin(k * z)
        out = p.copy()
        out[:, a] = p[:, a] * c - p[:, b] * s
        out[:, b] = p[:, a] * s + p[:, b] * c
        return out

    @staticmethod
    def reference_bend(co, k, center=0.0, limits=None, axis=2, direction=0):
        # Barr's closed form (fine away from k = 0)
        p = co.astype(np.float64)
        y, z = p[:, axis], p[:, direction]
        yh = y if limits is None else np.clip(y, *limits)
        th = k * (yh - center)
        out = p.copy()
        out[:, axis] = -np.sin(th) * (z - 1 / k) + center + np.cos(th) * (y - yh)
        out[:, direction] = np.cos(th) * (z - 1 / k) + 1 / k + np.sin(th) * (y - yh)
        return out

    def inputs(self):
        rng = np.random.default_rng(11)
        grid = self.rows_grid()
        return {"rows": grid, "random": rng.uniform(-1, 1, grid.shape).astype(np.float32),
                "rows64": grid.astype(np.float64)}

    def test_twist_matches_the_formula(self):
        for threads in ("1", "2", "3"):
            os.environ["MORPH_THREADS"] = threads
            for name, co in self.inputs().items():
                for axis in range(3):
                    for limits in (None, (-0.5, 0.25)):
                        with self.subTest(threads=threads, input=name, axis=axis, limits=limits):
                            got = gd.twist(co, 2.3, axis=axis, limits=limits)
                            self.assertEqual(got.dtype, co.dtype)
                            tol = 1e-6 if co.dtype == np.float32 else 1e-13
                            np.testing.assert_allclose(
                                got, self.reference_twist(co, 2.3, axis, limits), atol=tol)
                            np.testing.assert_array_equal(got[:, axis], co[:, axis])

    def test_bend_matches_the_closed_form(self):
        for threads in ("1", "2"):
            os.environ["MORPH_THREADS"] = threads
            for name, co in self.inputs().items():
                for axis, direction in ((2, 0), (0, 1), (1, 2)):
                    for limits in (None, (-0.4, 0.6)):
                        with self.subTest(threads=threads, input=name, axis=axis,
                                          limits=limits):
                            got = gd.bend(co, 0.9, center=0.1, limits=limits, axis=axis,
                                          direction=direction)
                            tol = 2e-6 if co.dtype == np.float32 else 1e-12
                            np.testing.assert_allclose(
                                got, self.reference_bend(co, 0.9, 0.1, limits, axis, direction),
                                atol=tol)
                            other = 3 - axis - direction
                            np.testing.assert_array_equal(got[:, other], co[:, other])

    def test_taper_matches_the_formula(self):
        for threads in ("1", "2"):
            os.environ["MORPH_THREADS"] = threads
            for name, co in self.inputs().items():
                for limits in (None, (-0.5, 0.5)):
                    with self.subTest(threads=threads, input=name, limits=limits):
                        got = gd.taper(co, start_scale=0.7, end_scale=1.9, limits=limits)
                        p = co.astype(np.float64)
                        lo, hi = (p[:, 2].min(), p[:, 2].max()) if limits is None else limits
                        zc = np.clip(p[:, 2], lo, hi)
                        s = (0.7 * (hi - zc) + 1.9 * (zc - lo)) / (hi - lo)
                        want = p * np.stack((s, s, np.ones_like(s)), 1)
                        tol = 1e-6 if co.dtype == np.float32 else 1e-13
                        np.testing.assert_allclose(got, want, atol=tol)

    def test_runs_and_elementwise_paths_agree_bit_for_bit(self):
        # The same rows, once in order (few runs) and once shuffled (no runs): equal results.
        co = self.rows_grid()
        order = np.random.default_rng(2).permutation(len(co))
        for call in (lambda c: gd.twist(c, 1.7), lambda c: gd.bend(c, 0.8, limits=(-0.3, 0.9)),
                     lambda c: gd.taper(c, start_scale=0.5)):
            np.testing.assert_array_equal(call(co)[order], call(co[order]))

    @staticmethod
    def runs_meshes():
        """Points whose third coordinate comes in runs of one length: a grid stood up, a
        UV sphere (a pole, rings of one length, a pole; also in float64) and three runs
        longer than a block."""
        rings, lon = 60, 400
        z = np.repeat(np.linspace(-0.9, 0.9, rings), lon)
        theta = np.tile(np.linspace(0.0, 2 * np.pi, lon, endpoint=False), rings)
        ring = np.stack((np.cos(theta), np.sin(theta), z), 1)
        sphere = np.concatenate(([[0.0, 0.0, -1.0]], ring, [[0.0, 0.0, 1.0]])).astype(np.float32)
        u = np.linspace(-1.0, 1.0, 40000)
        long_runs = np.stack((np.tile(u, 3), np.tile(u, 3) ** 2,
                              np.repeat([-0.5, 0.1, 0.7], 40000)), 1).astype(np.float32)
        return {"grid": TestFastPaths.rows_grid(), "sphere": sphere,
                "sphere64": sphere.astype(np.float64), "long runs": long_runs}

    def test_blocks_of_whole_runs(self):
        # Runs of one length are evaluated in blocks of whole runs: the blocks cover the
        # rows in order, and the results equal the per-row path's (shuffled: no runs) bit
        # for bit, along every axis, for C- and Fortran-ordered input, in one thread and
        # with the blocks split between threads.
        for name, mesh in self.runs_meshes().items():
            for ax in range(3):
                # the run coordinate moved to column ``ax``
                co = np.ascontiguousarray(mesh[:, [(2 - ax + i) % 3 for i in range(3)]])
                blocks = gd._Points(co, ax).run_blocks()
                with self.subTest(mesh=name, axis=ax):
                    self.assertTrue(blocks)
                    self.assertEqual([b.rows.start for b in blocks],
                                     [0] + [b.rows.stop for b in blocks[:-1]])
                    self.assertEqual(blocks[-1].rows.stop, len(co))
                    for b in blocks:
                        self.assertEqual(b.shape[0] * b.shape[1], b.rows.stop - b.rows.start)
                        self.assertEqual(b.shape[0], b.last - b.first)
                    # blocks of another size (as when split between threads): whole runs of
                    # at most that many rows (one run at least), covering the rows in order
                    for size in (2 * 4096, 5 * 4096):
                        other = gd._Points(co, ax).run_blocks(size)
                        self.assertEqual([b.rows.start for b in other],
                                         [0] + [b.rows.stop for b in other[:-1]])
                        self.assertEqual(other[-1].rows.stop, len(co))
                        for b in other:
                            self.assertLessEqual(b.rows.stop - b.rows.start,
                                                 max(size, b.shape[1]))
                order = np.random.default_rng(5).permutation(len(co))
                self.assertFalse(gd._Points(co[order], ax).run_blocks())
                d1, d2 = (ax + 1) % 3, (ax + 2) % 3
                calls = (lambda c: gd.taper(c, ax, 0.4, 0.9),
                         lambda c: gd.taper(c, ax, 0.5, 1.0, limits=(-0.5, 0.5)),
                         lambda c: gd.twist(c, 1.7, axis=ax),
                         lambda c: gd.twist(c, -0.6, axis=ax, limits=(-0.2, 0.4)),
                         lambda c: gd.bend(c, 0.8, axis=ax, direction=d1),
                         lambda c: gd.bend(c, 0.8, limits=(-0.3, 0.7), axis=ax, direction=d2),
                         lambda c: gd.Binding(c, ax).taper(0.3, 0.6))
                per_row = [call(co[order]) for call in calls]
                for threads, rows, split in (("1", gd._MIN_CHUNK_RUN_BLOCKS, gd._THREADED_BLOCK),
                                             ("2", 5000, 2500), ("3", 3000, 1100),
                                             ("2", 5000, gd._THREADED_BLOCK)):
                    os.environ["MORPH_THREADS"] = threads
                    # (few rows per block allowed: the threaded blocks are really of their
                    # own size, not the default ones again)
                    with mock.patch.object(gd, "_MIN_CHUNK_RUN_BLOCKS", rows), \
                            mock.patch.object(gd, "_THREADED_BLOCK", split), \
                            mock.patch.object(gd, "_ROWS_PER_RUN_BLOCK", 64):
                        default = gd._Points(co, ax).run_blocks()
                        if split < gd._BLOCK and max(b.shape[1] for b in default) < split:
                            self.assertNotEqual(
                                len(gd._Points(co, ax).run_blocks(split)), len(default))
                        for layout in (co, np.asfortranarray(co)):
                            for index, (call, want) in enumerate(zip(calls, per_row)):
                                with self.subTest(mesh=name, axis=ax, threads=threads,
                                                  split=split, fortran=layout is not co,
                                                  call=index):
                                    np.testing.assert_array_equal(call(layout)[order], want)

    def test_blocks_of_whole_runs_report_overflow(self):
        # A coordinate near float32's largest in the last block, scaled past it: reported
        # (not returned) on the block paths too, in one thread and on two; no warning.
        co = self.rows_grid().copy()
        co[-3, 0] = 3e38
        self.assertTrue(gd._Points(co, 2).run_blocks())
        for threads, rows in (("1", gd._MIN_CHUNK_RUN_BLOCKS), ("2", 5000)):
            os.environ["MORPH_THREADS"] = threads
            with mock.patch.object(gd, "_MIN_CHUNK_RUN_BLOCKS", rows), \
                    mock.patch.object(gd, "_THREADED_BLOCK", 2500), \
                    mock.patch.object(gd, "_ROWS_PER_RUN_BLOCK", 64), warnings.catch_warnings():
                warnings.simplefilter("error")
                for call in (lambda c: gd.taper(c, 2, 3.0, 2.0),
                             lambda c: gd.Binding(c, 2).taper(3.0, 2.0)):
                    with self.subTest(threads=threads), self.assertRaisesRegex(ValueError,
                                                                               "not finite"):
                        call(co)
                # the axis coordinate scaled past the largest, then copied back: finite
                big = self.rows_grid().copy()
                big[:, 2] = 2.95e38 + big[:, 2] * np.float32(5e36)
                out = gd.taper(big, 2, 1.5, 1.2)
                np.testing.assert_array_equal(out[:, 2], big[:, 2])
                self.assertTrue(np.isfinite(out).all())

    def test_runs_found_as_by_counting_every_change(self):
        # runs() looks at the first eighth of the rows first: the same answer as counting the
        # changes of every row, on columns whose changes are all in that eighth (as many as
        # allowed, one more), spread over all rows, or none
        m = 16 * 1000
        head = m // 8
        columns = {}
        for name, changes in (("allowed, in the head", m // 16 - 1),
                              ("one too many, in the head", m // 16)):
            v = np.zeros(m, np.float32)
            v[1:changes + 1] = np.arange(1, changes + 1)          # a change at each row
            v[changes + 1:] = changes                             # then none
            self.assertEqual(int(np.count_nonzero(v[1:] != v[:-1])), changes)
            self.assertLess(changes, head)
            columns[name] = v
        columns["spread"] = np.repeat(np.arange(m // 20), 20).astype(np.float32)
        tail = np.zeros(m, np.float32)
        tail[head:] = np.arange(m - head)                   # constant head, then all distinct
        columns["constant head, distinct tail"] = tail
        columns["all distinct"] = np.arange(m, dtype=np.float32)
        columns["constant"] = np.zeros(m, np.float32)
        for name, v in columns.items():
            with self.subTest(name):
                runs = int(np.count_nonzero(v[1:] != v[:-1])) + 1
                co = np.zeros((m, 3), np.float32)
                co[:, 2] = v
                found = gd._Points(co, 2).runs()
                self.assertEqual(bool(found), runs * 16 <= m)
                if name.startswith("allowed") or name in ("spread", "constant"):
                    self.assertTrue(found)
                else:
                    self.assertFalse(found)
                if found:
                    starts, lengths = found
                    self.assertEqual(len(lengths), runs)
                    self.assertEqual(int(lengths.sum()), m)

    def test_many_short_runs_make_no_blocks(self):
        # runs of two alternating lengths: no blocks (they would be too many), and none is
        # made to find that out (a per-call cost of the functions otherwise)
        lengths = np.tile([20, 30], 2000)
        co = np.zeros((lengths.sum(), 3), np.float32)
        co[:, 2] = np.repeat(np.arange(len(lengths)), lengths)
        self.assertTrue(gd._Points(co, 2).runs())
        with mock.patch.object(gd, "_Block", side_effect=AssertionError("a block was made")):
            self.assertFalse(gd._Points(co, 2).run_blocks())
        np.testing.assert_array_equal(gd.taper(co, 2, 0.5, 1.0),
                                      gd.taper(co[::-1], 2, 0.5, 1.0)[::-1])

    def test_threads_do_not_change_the_result(self):
        co = self.inputs()["random"]
        results = {}
        for threads in ("1", "2", "4"):
            os.environ["MORPH_THREADS"] = threads
            results[threads] = [gd.twist(co, 1.1), gd.bend(co, 0.5), gd.taper(co)]
        for a, b in zip(results["1"], results["2"]):
            np.testing.assert_array_equal(a, b)
        for a, b in zip(results["1"], results["4"]):
            np.testing.assert_array_equal(a, b)

    def test_bend_tiny_rate_is_stable_and_exact_at_the_centre_row(self):
        co = self.rows_grid(300)
        for k in (1e-30, 1e-9, 1e-5):
            with self.subTest(k=k):
                out = gd.bend(co, k)
                self.assertTrue(np.isfinite(out).all())
                # the displacement is about k |d| |z| + k d^2 / 2 <= 1.5 k here
                np.testing.assert_allclose(out, co, atol=1e-6 + 1.5 * k)
                if k >= 1e-9:   # the closed form itself loses 1/k's precision below
                    np.testing.assert_allclose(out, self.reference_bend(co, k), atol=1e-6)
        # rows with theta == 0 (y = centre) are reproduced exactly on the fast path
        co = np.zeros((100_000, 3), np.float32)
        co[:, 0] = np.linspace(-1, 1, len(co))
        out = gd.bend(co, 0.7)
        np.testing.assert_array_equal(out, co)

    def test_large_input_overflow_is_reported(self):
        co = self.rows_grid().copy()
        co[5, 0] = 3e38
        co[5, 1] = 3e38
        with self.assertRaisesRegex(ValueError, "not finite"):
            gd.twist(co, 0.7)

    def test_taper_overflow_is_reported_with_runs_and_without(self):
        # a scale above 1 on coordinates near float32's largest overflows: reported, whether
        # the scales are made once per run (rows of equal z) or per row (shuffled)
        co = self.rows_grid().copy()
        co[5, 0] = 3e38
        order = np.random.default_rng(3).permutation(len(co))
        for points in (co, co[order]):
            for scales in ((3.0, 1.0), (-2.0, 0.5)):
                with self.assertRaisesRegex(ValueError, "not finite"):
                    gd.taper(points, 2, *scales)
                with self.assertRaisesRegex(ValueError, "not finite"):
                    gd.Binding(points, 2).taper(*scales)
            # scales of at most 1 cannot overflow: finite, no check needed
            out = gd.Binding(points, 2).taper(1.0, -1.0)
            self.assertTrue(np.isfinite(out).all())

    def test_input_not_modified(self):
        # large (blocks, threads) and tiny inputs: one row is a contiguous column slice
        for co in (self.rows_grid(), np.array([[0.7, -0.3, 1.25]]),
                   np.array([[0.7, -0.3, 1.25]], np.float32), self.rows_grid()[:2]):
            before = co.copy()
            for axis in range(3):
                gd.twist(co, 1.0, axis=axis)
                gd.bend(co, 1.0, limits=(-0.2, 0.2), axis=axis, direction=(axis + 1) % 3)
                gd.taper(co, axis=axis, limits=(-0.5, 0.5))
            np.testing.assert_array_equal(co, before)


class TestParallel(unittest.TestCase):
    def setUp(self):
        self._env = os.environ.get("MORPH_THREADS")

    def tearDown(self):
        if self._env is None:
            os.environ.pop("MORPH_THREADS", None)
        else:
            os.environ["MORPH_THREADS"] = self._env

    def test_slices_cover_the_range_in_order(self):
        from morph_addon import parallel
        for threads in ("1", "2", "3", "4"):
            os.environ["MORPH_THREADS"] = threads
            for n, min_chunk in ((0, 1), (1, 1), (10, 3), (1000, 100), (1001, 7)):
                got = parallel.run_chunks(lambda s: (s.start, s.stop), n, min_chunk)
                self.assertEqual(got[0][0], 0)
                self.assertEqual(got[-1][1], n)
                for (_, stop), (start, _) in zip(got, got[1:]):
                    self.assertEqual(stop, start)
                self.assertLessEqual(len(got), int(threads))
                if len(got) > 1:
                    self.assertTrue(all(b - a >= min_chunk for a, b in got))

    def test_one_thread_is_a_plain_call(self):
        import threading
        from morph_addon import parallel
        os.environ["MORPH_THREADS"] = "1"
        names = parallel.run_chunks(lambda s: threading.current_thread().name, 10 ** 6, 1)
        self.assertEqual(names, [threading.current_thread().name])

    def test_thread_count(self):
        from morph_addon import parallel
        os.environ["MORPH_THREADS"] = "3"
        self.assertEqual(parallel.thread_count(), 3)
        os.environ["MORPH_THREADS"] = "junk"
        self.assertIn(parallel.thread_count(), (1, 2, 3, 4))
        os.environ.pop("MORPH_THREADS")
        self.assertTrue(1 <= parallel.thread_count() <= 4)

    def test_errors_reach_the_caller(self):
        from morph_addon import parallel
        os.environ["MORPH_THREADS"] = "2"

        def fail_second(s):
            if s.start > 0:
                raise ValueError("second slice")
            return 1

        with self.assertRaisesRegex(ValueError, "second slice"):
            parallel.run_chunks(fail_second, 1000, 10)
        self.assertEqual(parallel.run_chunks(lambda s: s.stop - s.start, 1000, 10), [500, 500])


class TestWarpDisplace(unittest.TestCase):
    """warp.displace (the per-frame step of the pull) against the plain formula."""

    def test_matches_the_formula_and_pull(self):
        rng = np.random.default_rng(4)
        co = rng.uniform(-1, 1, (500, 3))
        w = np.where(rng.random(500) < 0.2, rng.random(500), 0.0)
        d = np.array([0.3, -0.2, 1.5])
        for dtype in (np.float32, np.float64):
            c = co.astype(dtype)
            want = (c.astype(np.float64) + w[:, None] * d).astype(dtype)
            for moving in (None, np.flatnonzero(w)):
                got = warp.displace(c, w, d, moving)
                self.assertEqual(got.dtype, dtype)
                np.testing.assert_array_equal(got, want)
        per_vertex = rng.normal(size=(500, 3))
        np.testing.assert_array_equal(warp.displace(co, w, per_vertex), co + w[:, None] * per_vertex)
        edges = np.stack((np.arange(499), np.arange(1, 500)), 1)
        weights = warp.pull_weights(warp.distance(co, edges, [0]), 5, 0)
        np.testing.assert_array_equal(warp.pull(co, edges, [0], d, 5, 0),
                                      warp.displace(co, weights, d))

    def test_input_kept_and_bad_input(self):
        co = np.zeros((4, 3), np.float32)
        before = co.copy()
        out = warp.displace(co, [1.0, 0.0, 0.5, 0.0], (0, 0, 2))
        np.testing.assert_array_equal(co, before)
        np.testing.assert_array_equal(out[:, 2], [2.0, 0.0, 1.0, 0.0])
        for args, message in ((([1.0, 0.0], (0, 0, 1)), "one value per vertex"),
                              (([1.0, 0, 0, 0], (0, 0, 1), [7]), "outside"),
                              (([1.0, 1.0, 0, 0], (0, 0, 1), [0]), "leaves out"),
                              (([np.nan, 0, 0, 0], (0, 0, 1)), "NaN"),
                              (([1.0, 0, 0, 0], (0, 0, 3e38 * 10)), "")):
            with self.subTest(message=message), self.assertRaisesRegex(ValueError, message):
                warp.displace(co, *args)
        big = np.full((2, 3), 3e38, np.float32)
        with self.assertRaisesRegex(ValueError, "not finite"):
            warp.displace(big, [1.0, 1.0], (3e38, 0, 0))
