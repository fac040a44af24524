# SPDX-License-Identifier: GPL-3.0-or-later
"""Tests of morph_addon.expr, the safe matrix-field expression compiler (techniques §4)."""

import ast
import math
import os
import pathlib
import subprocess
import sys
import unittest
import warnings

import numpy as np

import morph_addon
from morph_addon import expr
from morph_addon.expr import compile_expression, compile_matrix

REPO_ROOT = pathlib.Path(morph_addon.__file__).resolve().parent.parent


def ev(source, **values):
    return compile_expression(source)(**values)


def _run_isolated(code, timeout=60):
    """Run ``code`` in a fresh interpreter (so a hang fails by timeout instead of hanging)."""
    env = dict(os.environ, PYTHONPATH=str(REPO_ROOT))
    return subprocess.run([sys.executable, "-c", code], cwd=str(REPO_ROOT), env=env,
                          capture_output=True, text=True, timeout=timeout)


class TestEvaluation(unittest.TestCase):
    def test_arithmetic_hand_values(self):
        self.assertEqual(float(ev("x + 2*y", x=1.0, y=3.0)), 7.0)
        self.assertEqual(float(ev("2**3")), 8.0)
        self.assertEqual(float(ev("7 % 3")), 1.0)
        self.assertEqual(float(ev("-7 % 3")), 2.0)  # Python/numpy modulo sign convention
        self.assertEqual(float(ev("7/2")), 3.5)  # true division, never integer division
        self.assertEqual(float(ev("2**-1")), 0.5)  # ints are floats: no integer-power error
        self.assertEqual(float(ev("-x + +y - (1 - z)", x=1, y=2, z=3)), 3.0)
        self.assertEqual(float(ev("2*pi")), 2 * math.pi)
        self.assertEqual(float(ev("e")), math.e)
        self.assertEqual(float(ev("1e3 + 0x10 + 1_000")), 2016.0)
        self.assertEqual(float(ev("  x + 1\n", x=1.0)), 2.0)  # surrounding whitespace is fine
        self.assertEqual(compile_expression(" x ").source, " x ")

    def test_functions(self):
        v = np.array([0.1, 0.5, 0.9])
        for name in ("sin", "cos", "tan", "arcsin", "arccos", "arctan", "sinh", "cosh", "tanh",
                     "exp", "log", "log10", "sqrt", "floor", "ceil", "sign", "radians", "degrees"):
            with self.subTest(name=name):
                np.testing.assert_array_equal(ev(f"{name}(x)", x=v), getattr(np, name)(v))
        np.testing.assert_array_equal(ev("abs(x)", x=[-2.0, 3.0]), [2.0, 3.0])
        self.assertAlmostEqual(float(ev("arctan2(1, 1)")), math.pi / 4, places=15)
        self.assertEqual(float(ev("hypot(3, 4)")), 5.0)
        np.testing.assert_array_equal(ev("minimum(x, 1)", x=[0.0, 2.0]), [0.0, 1.0])
        np.testing.assert_array_equal(ev("maximum(x, 1)", x=[0.0, 2.0]), [1.0, 2.0])
        np.testing.assert_array_equal(ev("clip(x, 0, 1)", x=[-1.0, 0.5, 2.0]), [0.0, 0.5, 1.0])
        self.assertEqual(float(ev("sin(pi/2) + cos(0)")), 2.0)

    def test_float_semantics_without_warnings_or_exceptions(self):
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            self.assertEqual(float(ev("1/0")), math.inf)
            self.assertTrue(math.isnan(float(ev("0/0"))))
            self.assertTrue(math.isnan(float(ev("(-8)**(1/3)"))))  # not complex
            self.assertTrue(math.isnan(float(ev("sqrt(-1)"))))
            self.assertEqual(float(ev("10**10**10")), math.inf)
            self.assertEqual(float(ev("9**9**9**9")), math.inf)
            self.assertEqual(float(ev("1" + "0" * 400)), math.inf)  # huge int literal
            self.assertEqual(float(ev("exp(1000)")), math.inf)

    def test_power_tower_does_not_hang(self):
        code = ("from morph_addon.expr import compile_expression as c\n"
                "print(float(c('9**9**9**9')()), float(c('(9**9)**(9**9)**9')()))\n")
        result = _run_isolated(code, timeout=60)
        self.assertEqual(result.returncode, 0, result.stderr)
        self.assertEqual(result.stdout.split(), ["inf", "inf"])

    def test_broadcasting_and_dtype(self):
        out = ev("x*y", x=np.arange(3), y=2)
        self.assertEqual((out.shape, out.dtype), ((3,), np.float64))
        np.testing.assert_array_equal(out, [0.0, 2.0, 4.0])
        out = ev("x + y", x=np.zeros((3, 1)), y=np.arange(4.0))
        self.assertEqual(out.shape, (3, 4))
        out = ev("1", x=np.zeros(5))  # constant broadcast to the inputs' shape
        np.testing.assert_array_equal(out, np.ones(5))
        self.assertEqual(ev("2").shape, ())
        out = ev("x", x=np.zeros(2, np.float32))
        self.assertEqual(out.dtype, np.float64)

    def test_result_is_new_array(self):
        x = np.array([1.0, 2.0])
        out = ev("x", x=x)
        self.assertFalse(np.shares_memory(out, x))
        out[0] = 9.0
        np.testing.assert_array_equal(x, [1.0, 2.0])

    def test_uses_and_source(self):
        e = compile_expression("x*t + sin(z) + pi")
        self.assertEqual(e.uses, frozenset({"x", "t", "z"}))
        self.assertEqual(e.source, "x*t + sin(z) + pi")
        self.assertEqual(compile_expression("1 + 2").uses, frozenset())

    def test_custom_variables(self):
        e = compile_expression("a*b", variables=("a", "b"))
        self.assertEqual(float(e(a=2, b=3)), 6.0)
        with self.assertRaisesRegex(ValueError, r"name 'x' is not allowed"):
            compile_expression("x", variables=("a",))
        for variables in (("pi",), ("sin",), ("__x",), ("1a",), (3,), ("a", "a")):
            with self.subTest(variables=variables):
                with self.assertRaisesRegex(ValueError, r"^compile_expression: variable"):
                    compile_expression("1", variables=variables)

    def test_call_errors(self):
        e = compile_expression("x + y")
        with self.assertRaisesRegex(ValueError, r"missing value for variable 'y'"):
            e(x=1.0)
        with self.assertRaisesRegex(ValueError, r"'w' is not a variable"):
            e(x=1.0, y=2.0, w=3.0)
        with self.assertRaisesRegex(ValueError, r"is not a variable"):
            e(**{"x": 1.0, "y": 2.0, "__class__": 1})
        with self.assertRaisesRegex(ValueError, r"do not broadcast"):
            e(x=np.zeros(3), y=np.zeros(4))
        for bad in (np.nan, np.inf, "1", None, 1j, np.array([True])):
            with self.subTest(bad=bad):
                with self.assertRaisesRegex(ValueError, r"^Expression: "):
                    e(x=bad, y=1.0)

    def test_cached_and_immutable(self):
        self.assertIs(compile_expression("x + 1"), compile_expression("x + 1"))
        e = compile_expression("x + 1")
        with self.assertRaises(AttributeError):
            e.source = "__import__('os')"
        with self.assertRaises(ValueError):
            expr.Expression("1", ("x",), frozenset(), lambda env: 1.0)


class TestRefusals(unittest.TestCase):
    CASES = {
        "__import__('os')": r"'__import__' is not allowed",
        "x.__class__": r"attribute access \('\.__class__'\)",
        "x.__class__.__bases__[0].__subclasses__()": r"not allowed",
        "().__class__": r"attribute access",
        "lambda: 1": r"lambda",
        "(lambda x: x)(1)": r"lambda",
        "[1]*10": r"lists are not allowed",
        "open('f')": r"function 'open' is not allowed",
        "eval('1')": r"function 'eval' is not allowed",
        "exec('1')": r"function 'exec' is not allowed",
        "getattr(x, 'a')": r"function 'getattr' is not allowed",
        "__builtins__": r"name '__builtins__' is not allowed",
        "os": r"name 'os' is not allowed",
        "sin": r"function 'sin' must be called",
        "np.sin(x)": r"attribute access \('\.sin'\)",
        "sin(x, y)": r"'sin' takes 1 argument, got 2",
        "clip(x, 1)": r"'clip' takes 3 arguments, got 2",
        "hypot(x)": r"'hypot' takes 2 arguments, got 1",
        "sin(x=1)": r"keyword arguments",
        "sin(*[x])": r"starred",
        "x[0]": r"subscripts",
        "x[1:2]": r"subscripts",
        "[v for v in x]": r"list comprehensions",
        "{v for v in x}": r"set comprehensions",
        "(v for v in x)": r"generator expressions",
        "{}": r"dicts",
        "{1}": r"sets",
        "(1, 2)": r"tuples",
        "x < y": r"comparisons",
        "x and y": r"boolean operators",
        "x if y else z": r"conditional expressions",
        "not x": r"operator 'not'",
        "~x": r"operator '~'",
        "x // 2": r"operator '//'",
        "x @ y": r"operator '@'",
        "x << 1": r"operator '<<'",
        "x ^ y": r"operator '\^'",
        "'abc'": r"string constants",
        "b'abc'": r"constant b'abc'",
        "f'{x}'": r"f-strings",
        "True": r"constant True",
        "None": r"constant None",
        "...": r"constant Ellipsis",
        "1j": r"constant 1j",
        "(y := 1)": r"assignment expressions",
        "x +": r"syntax error",
        "import os": r"syntax error",
        "x = 1": r"syntax error",
        "": r"empty",
        "   ": r"empty",
        "yield x": r"syntax error|yield",
        "\0": r"syntax error",
    }

    def test_refused_with_specific_message(self):
        for source, pattern in self.CASES.items():
            with self.subTest(source=source):
                with self.assertRaisesRegex(ValueError, r"^compile_expression: .*" + pattern):
                    compile_expression(source)

    def test_non_string_source(self):
        for source in (None, 1, b"x", ["x"]):
            with self.assertRaisesRegex(ValueError, r"^compile_expression: source must be a string"):
                compile_expression(source)

    def test_length_bound(self):
        compile_expression("x" + " + x" * 20)
        with self.assertRaisesRegex(ValueError, r"too long \(1001 characters"):
            compile_expression("1" + " " * 1000)

    def test_depth_bound(self):
        self.assertEqual(float(ev("-" * 30 + "x", x=2.0)), 2.0)
        self.assertEqual(float(ev("sin(" * 10 + "0" + ")" * 10)), 0.0)
        with self.assertRaisesRegex(ValueError, r"nested too deeply"):
            compile_expression("-" * 50 + "x")
        with self.assertRaisesRegex(ValueError, r"nested too deeply"):
            compile_expression("x" + "+x" * 60)
        with self.assertRaisesRegex(ValueError, r"^compile_expression: "):
            compile_expression("-" * 999 + "x")

    def test_node_bound(self):
        def balanced(leaves):
            if leaves == 1:
                return "x"
            half = leaves // 2
            return f"({balanced(half)}+{balanced(leaves - half)})"

        small = balanced(64)
        self.assertEqual(float(ev(small, x=1.0)), 64.0)
        big = balanced(128)
        self.assertLess(len(big), 1000)
        with self.assertRaisesRegex(ValueError, r"too large \(more than 500 syntax nodes\)"):
            compile_expression(big)

    def test_deeply_nested_input_is_refused_quickly(self):
        # 100000-deep nestings: refused (ValueError), never a RecursionError or a crash
        for source in ("(" * 100000 + "x" + ")" * 100000, "-" * 100000 + "x",
                       "sin(" * 100000 + "x" + ")" * 100000):
            with self.assertRaisesRegex(ValueError, r"^compile_expression: expression too long"):
                compile_expression(source)
        code = ("from morph_addon.expr import compile_expression as c\n"
                "import morph_addon.expr as m\n"
                "m.MAX_SOURCE_LENGTH = 10**7\n"  # bypass the length bound: parser limits next
                "for s in ['(' * 100000 + 'x' + ')' * 100000, '-' * 100000 + 'x',\n"
                "          'x' + '**x' * 100000]:\n"
                "    try:\n"
                "        c(s)\n"
                "    except ValueError as exc:\n"
                "        print('refused')\n")
        result = _run_isolated(code, timeout=120)
        self.assertEqual(result.returncode, 0, result.stderr)
        self.assertEqual(result.stdout.split(), ["refused"] * 3)

    def test_module_never_evaluates_code(self):
        tree = ast.parse(pathlib.Path(expr.__file__).read_text(encoding="utf-8"))
        banned = {"eval", "exec", "compile", "__import__", "getattr", "globals", "locals"}
        for node in ast.walk(tree):
            if isinstance(node, ast.Call):
                f = node.func
                name = f.id if isinstance(f, ast.Name) else getattr(f, "attr", None)
                self.assertNotIn(name, banned, ast.dump(node))


class TestMatrix(unittest.TestCase):
    ROT_T = ["cos(t)", "-sin(t)", "0", "sin(t)", "cos(t)", "0", "0", "0", "1"]

    def test_rotation_about_z_by_time(self):
        m = compile_matrix(self.ROT_T)
        self.assertTrue(m.uses_time)
        co = np.array([[1.0, 0.0, 0.0], [0.0, 2.0, 5.0]])
        out = m(co, t=math.pi / 2)
        self.assertEqual((out.shape, out.dtype), ((2, 3, 3), np.float64))
        np.testing.assert_allclose(out[0], [[0, -1, 0], [1, 0, 0], [0, 0, 1]], atol=1e-15)
        np.testing.assert_allclose(np.einsum("nij,nj->ni", out, co),
                                   [[0.0, 1.0, 0.0], [-2.0, 0.0, 5.0]], atol=1e-15)

    def test_point_dependent_entries(self):
        m = compile_matrix([["x", "0", "0"], ["0", "y*z", "0"], ["1", "0", "t"]])
        self.assertFalse(compile_matrix(["x", "0", "0", "0", "y*z", "0", "1", "0", "1"]).uses_time)
        self.assertEqual(m.uses, frozenset({"x", "y", "z", "t"}))
        out = m(np.array([[2.0, 3.0, 4.0]]), t=0.5)
        np.testing.assert_array_equal(out[0], [[2, 0, 0], [0, 12, 0], [1, 0, 0.5]])
        out = m(np.zeros((0, 3)))
        self.assertEqual(out.shape, (0, 3, 3))
        self.assertEqual(m.entries[4], "y*z")

    def test_errors_name_the_entry(self):
        entries = ["1"] * 9
        entries[5] = "os"
        with self.assertRaisesRegex(ValueError, r"^compile_matrix: matrix entry m12: name 'os' is not allowed$"):
            compile_matrix(entries)
        entries = ["__import__('os').system('x')"] + ["0"] * 8
        with self.assertRaisesRegex(ValueError, r"^compile_matrix: matrix entry m00: "):
            compile_matrix(entries)
        entries = ["0"] * 8 + [3]
        with self.assertRaisesRegex(ValueError, r"^compile_matrix: matrix entry m22: source must be a string"):
            compile_matrix(entries)
        with self.assertRaisesRegex(ValueError, r"^compile_matrix: matrix entry m00: name 't' is not allowed"):
            compile_matrix(self.ROT_T, variables=("x", "y", "z"))
        entries = ["x", "t"] + ["0"] * 7
        with self.assertRaisesRegex(ValueError, r"^compile_matrix: matrix entry m01: name 't' is not allowed"):
            compile_matrix(entries, variables=("x", "y", "z"))

    def test_bad_entry_lists(self):
        for entries in (["1"] * 8, ["1"] * 10, "x" * 9, None, [["1", "2"], ["3"], ["4"]], 5):
            with self.subTest(entries=entries):
                with self.assertRaisesRegex(ValueError, r"^compile_matrix: entries"):
                    compile_matrix(entries)
        with self.assertRaisesRegex(ValueError, r"^compile_matrix: variables must include"):
            compile_matrix(["1"] * 9, variables=("x", "frame"))

    def test_extra_parameters(self):
        # m00 = 1 + a z, others identity: the point (2, 0, 3) with a = 0.5 -> x' = 2 * 2.5.
        m = compile_matrix(["1 + a*z", "0", "0", "0", "1", "0", "0", "0", "b"],
                           variables=("x", "y", "z", "t", "a", "b"))
        out = m(np.array([[2.0, 0.0, 3.0]]), a=0.5, b=-1.0)
        self.assertAlmostEqual(out[0, 0, 0], 2.5)
        self.assertAlmostEqual(out[0, 2, 2], -1.0)
        with self.assertRaisesRegex(ValueError, r"^MatrixExpression: no value given for 'b'"):
            m(np.zeros((1, 3)), a=1.0)
        with self.assertRaisesRegex(ValueError, r"^MatrixExpression: unknown parameter 'q'"):
            m(np.zeros((1, 3)), a=1.0, b=1.0, q=2.0)
        with self.assertRaisesRegex(ValueError, r"^MatrixExpression: unknown parameter 'x'"):
            m(np.zeros((1, 3)), a=1.0, b=1.0, x=2.0)

    def test_bad_call_arguments(self):
        m = compile_matrix(self.ROT_T)
        with self.assertRaisesRegex(ValueError, r"^MatrixExpression: t"):
            m(np.zeros((2, 3)), t=np.nan)
        with self.assertRaisesRegex(ValueError, r"^MatrixExpression: co"):
            m(np.zeros((2, 2)))
        with self.assertRaisesRegex(ValueError, r"^MatrixExpression: co"):
            m(np.array([[np.nan, 0.0, 0.0]]))

    def test_cached(self):
        self.assertIs(compile_matrix(self.ROT_T), compile_matrix(list(self.ROT_T)))


if __name__ == "__main__":
    unittest.main()
