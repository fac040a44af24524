# SPDX-License-Identifier: GPL-3.0-or-later
"""Seeded fuzzing of the public functions of the pure-numpy core (``morph_addon``).

The contract of every public core function: it returns a valid result (finite arrays of the
documented shape and dtype) or raises ``ValueError`` with a message; it never raises another
exception type, never hangs, never mutates its inputs, and never lets a numpy RuntimeWarning
escape (every call runs under ``warnings.simplefilter("error")``).

For each function a generator builds argument sets from a valid baseline, then replaces some
arguments with edge or garbage values: wrong shapes and ndim, empty ``(0, 3)`` and ``(1, 3)``
arrays, float32/float64/int/bool/object/complex dtypes, NaN, inf, duplicate points,
zero-area faces, out-of-range indices, huge (1e300) and tiny (1e-300) coordinates, None,
strings, lists and nested (ragged) lists.

Reproducible: the seed of every case is ``MORPH_FUZZ_SEED`` (default 20240611) plus the
function's index and the case number; a failure prints the function, the case seed and the
arguments' repr (shapes and dtypes), and ``FuzzCase.replay(name, seed)`` rebuilds the case.
``MORPH_FUZZ_LONG=1`` (or any integer N > 1) multiplies the number of cases.
"""

import copy
import os
import time
import unittest
import warnings

import numpy as np

from morph_addon import blend_space, expr, ffd, global_deform, grid2d, polyline, warp
from morph_addon.morphing import axial, overlay, same, star, topology
from morph_addon.morphing import sphere_mapping as sphere
from morph_addon.morphing import sphere_morphing as spherical

BASE_SEED = int(os.environ.get("MORPH_FUZZ_SEED", "20240611"))
_LONG = os.environ.get("MORPH_FUZZ_LONG", "")
MULTIPLIER = (10 if _LONG.strip() in ("1", "yes", "true") else max(1, int(_LONG))) if _LONG else 1
TIME_LIMIT = 3.0    # seconds per call (all inputs are small)

# ------------------------------------------------------------------------------ tiny meshes

_TET_V = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]])
_TET_F = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
_OCT_V = np.array([[1.0, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]])
_OCT_F = np.array([[0, 2, 4], [2, 1, 4], [1, 3, 4], [3, 0, 4],
                   [2, 0, 5], [1, 2, 5], [3, 1, 5], [0, 3, 5]])
_CUBE_V = np.array([[x, y, z] for x in (0.0, 1) for y in (0.0, 1) for z in (0.0, 1)])
_CUBE_F = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
                    [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]])
MESHES = [(_TET_V, _TET_F), (_OCT_V, _OCT_F), (_CUBE_V, _CUBE_F)]


# ------------------------------------------------------------------------------ generators

class Gen:
    """Random values, valid and invalid, from one seeded generator."""

    def __init__(self, seed):
        self.rng = np.random.default_rng(seed)

    def p(self, prob):
        return self.rng.random() < prob

    def pick(self, seq):
        return seq[int(self.rng.integers(len(seq)))]

    def garbage(self):
        """A value that is not a sensible argument of any kind."""
        r = self.rng
        options = [
            lambda: None, lambda: "abc", lambda: "", lambda: b"xy", lambda: [],
            lambda: [[1, 2], [3]], lambda: [[[1.0, 2.0, 3.0]]], lambda: {"a": 1},
            lambda: object(), lambda: True, lambda: np.bool_(False), lambda: 1 + 2j,
            lambda: float("nan"), lambda: float("inf"), lambda: -float("inf"), lambda: 1e300,
            lambda: -1, lambda: 0, lambda: 10 ** 30, lambda: np.int8(3), lambda: 2.5,
            lambda: np.array([1, "a"], dtype=object), lambda: np.zeros((2, 3), complex),
            lambda: np.ones((2, 3), bool), lambda: np.zeros((0,)), lambda: np.zeros((0, 0)),
            lambda: np.zeros((2, 3, 1)), lambda: r.standard_normal(int(r.integers(0, 5))),
            lambda: np.array(np.nan), lambda: np.array([np.inf, 0, 0]), lambda: (1, 2),
            lambda: [1.0, 2.0, 3.0], lambda: np.array(["1", "2", "3"]), lambda: slice(1),
            lambda: np.datetime64("2020-01-01"), lambda: np.zeros((3,), np.float16),
            lambda: np.array([[None, None, None]]), lambda: np.float32(1e38) * 10,
        ]
        with np.errstate(all="ignore"):
            return self.pick(options)()

    def scale(self):
        return self.pick([1.0, 1.0, 1.0, 1e300, 1e-300, 1e150, 1e-150, 1e8, 0.0])

    def array(self, shape, kind="f"):
        """A random array of ``shape`` with random dtype and pathological values."""
        r = self.rng
        with np.errstate(all="ignore"):
            a = r.standard_normal(shape) * self.scale()
            if self.p(0.15) and a.size:
                a.flat[int(r.integers(a.size))] = self.pick([np.nan, np.inf, -np.inf])
            if self.p(0.15) and a.ndim >= 1 and a.shape[0] > 1:
                a[1:] = a[0]                                     # all duplicates
            elif self.p(0.15) and a.ndim >= 1 and a.shape[0] > 1:
                a[-1] = a[0]                                     # one duplicate
            dtype = self.pick([np.float64, np.float64, np.float64, np.float32, np.int64,
                               np.int32, bool, object, complex, np.uint8]) if kind == "f" \
                else kind
            if dtype in (np.int64, np.int32, np.uint8, bool):
                a = np.nan_to_num(a, nan=0, posinf=1e6, neginf=-1e6).clip(-1e6, 1e6)
                a = np.round(a * 3)
            a = a.astype(dtype)
        if self.p(0.1):
            return a.tolist()
        return a

    def points(self, dim=3, max_n=8, valid=0.6):
        r = self.rng
        if self.p(0.08):
            return self.garbage()
        if self.p(valid):
            n = int(r.integers(1, max_n + 1))
            a = r.standard_normal((n, dim))
            if self.p(0.15):
                a = a * self.scale()
            if self.p(0.3):
                with np.errstate(all="ignore"):
                    a = a.astype(np.float32)
            return a if self.p(0.9) else a.tolist()
        shape = self.pick([(0, dim), (1, dim), (int(r.integers(2, max_n + 1)), dim),
                           (3,), (2, dim + 1), (2, dim - 1), (1, 1, dim), (0,), (4, 0)])
        return self.array(shape)

    def scalar(self, lo=-3.0, hi=3.0):
        if self.p(0.15):
            return self.garbage()
        if self.p(0.1):
            return self.pick([0, 0.0, 1, -1, 1e300, -1e300, 1e-300, np.float32(2.0), np.int64(2),
                              np.array(1.5), np.nan, np.inf])
        return float(self.rng.uniform(lo, hi))

    def integer(self, lo, hi):
        if self.p(0.15):
            return self.garbage()
        if self.p(0.1):
            return self.pick([lo - 1, hi + 1, 0, -1, 2 ** 40, np.int64(lo), float(lo)])
        return int(self.rng.integers(lo, hi + 1))

    def vec(self, dim=3):
        if self.p(0.2):
            if self.p(0.5):
                return self.garbage()
            return self.array(self.pick([(dim,), (dim + 1,), (1, dim), (0,)]))
        v = self.rng.standard_normal(dim)
        return v if self.p(0.8) else v.tolist()

    def limits(self):
        if self.p(0.4):
            return None
        if self.p(0.2):
            return self.garbage()
        lo = float(self.rng.uniform(-2, 1))
        options = [(lo, lo + float(self.rng.uniform(0, 2))), (lo, lo), (1.0, -1.0),
                   (-np.inf, lo), (lo, np.inf), (np.nan, 1.0), [lo, lo + 1], (lo, lo + 1e-300),
                   (-1e300, 1e300), np.array([lo, lo + 1]), (lo, lo + 1, 2)]
        return self.pick(options)

    def edges(self, n):
        r = self.rng
        if self.p(0.1):
            return self.garbage()
        m = int(r.integers(0, 2 * n + 2))
        if self.p(0.8) and n > 0:
            e = r.integers(0, n, (m, 2))
        else:
            e = r.integers(-2, n + 3, (m, 2))
        if self.p(0.1):
            e = e.astype(self.pick([np.float64, np.uint8, bool, object, np.int32]))
        if self.p(0.05):
            e = e.reshape(-1)
        return e if self.p(0.9) else e.tolist()

    def seeds(self, n):
        r = self.rng
        if self.p(0.1):
            return self.garbage()
        if self.p(0.3):
            return r.random(n) < 0.3 if self.p(0.8) else r.random(n + 1) < 0.5
        k = int(r.integers(0, n + 2))
        hi = n if (self.p(0.85) and n > 0) else n + 2
        s = r.integers(-1 if hi > n else 0, max(hi, 1), k)
        return s if self.p(0.8) else s.tolist()

    def degrees(self):
        if self.p(0.15):
            return self.pick([self.garbage(), (0, 1, 1), (17, 1, 1), (1, 1), (1.0, 2, 2),
                              (True, 1, 1), (-1, 2, 2), (2, 2, 2, 2), np.array([1, 2, 3])])
        return tuple(int(v) for v in self.rng.integers(1, 4, 3))

    def box(self):
        """origin, S, T, U (mostly a valid box)."""
        r = self.rng
        if self.p(0.7):
            o = r.standard_normal(3)
            m = np.eye(3) * r.uniform(0.5, 2, 3) + 0.2 * r.standard_normal((3, 3))
            S, T, U = m
            if self.p(0.1):
                U = S + T                      # coplanar
            if self.p(0.05):
                S = np.zeros(3)
            if self.p(0.05):
                o, S, T, U = (v * self.pick([1e300, 1e-300, 1e150]) for v in (o, S, T, U))
            return [o, S, T, U]
        return [self.vec() for _ in range(4)]

    def control_points(self, degrees=None):
        r = self.rng
        if not _valid_degrees(degrees) or self.p(0.15):
            if self.p(0.3):
                return self.garbage()
            shape = self.pick([(2, 2, 2, 3), (2, 3, 4, 3), (1, 2, 2, 3), (2, 2, 2, 2),
                               (2, 2, 3), (18, 2, 2, 3), (0, 2, 2, 3), (2, 2, 2, 3, 1)])
            return self.array(shape)
        shape = tuple(int(d) + 1 for d in degrees) + (3,)
        g = np.stack(np.meshgrid(*[np.linspace(0, 1, s) for s in shape[:3]], indexing="ij"), -1)
        g = g + 0.1 * r.standard_normal(shape)
        if self.p(0.1):
            g = g * self.scale()
        if self.p(0.05):
            g.flat[0] = np.nan
        if self.p(0.1):
            with np.errstate(all="ignore"):
                g = g.astype(np.float32)
        return g

    def mesh(self):
        """(vertices, faces) of a tiny closed mesh, sometimes broken."""
        r = self.rng
        v, f = self.pick(MESHES)
        v = v * r.uniform(0.5, 2) + r.standard_normal(3)
        f = f.copy()
        if self.p(0.5):
            return v, f
        choice = int(r.integers(12))
        if choice == 0:
            f[int(r.integers(len(f)))] = f[int(r.integers(len(f)))][::-1]  # flipped face
        elif choice == 1:
            f[0, 0] = len(v) + int(r.integers(0, 3))                        # out of range
        elif choice == 2:
            f[0, 0] = -1
        elif choice == 3:
            f[0, 1] = f[0, 0]                                               # repeated index
        elif choice == 4:
            v = v.copy()
            v[f[0, 1]] = v[f[0, 0]]                                         # zero-area face
        elif choice == 5:
            f = f[:-1]                                                      # open mesh
        elif choice == 6:
            v = v * self.pick([1e300, 1e-300, 1e150, 1e-150, 0.0])
        elif choice == 7:
            v = v.copy()
            v[0, 0] = self.pick([np.nan, np.inf])
        elif choice == 8:
            v = self.points(max_n=6)
        elif choice == 9:
            f = self.edges(len(v)) if self.p(0.5) else self.garbage()
        elif choice == 10:
            f = f.astype(self.pick([np.float64, np.uint16, bool, object, np.float32]))
        else:
            v = np.vstack([v, v])                                           # loose vertices
            f = np.vstack([f, f])                                           # duplicate faces
        return v, f


# ------------------------------------------------------------------------------ checking

def _describe(value, depth=0):
    """A short repr of an argument: shape and dtype of arrays, repr of small values."""
    if isinstance(value, np.ndarray):
        if value.size <= 12:
            return f"np.array({value.tolist()!r}, dtype={value.dtype})"
        return f"ndarray(shape={value.shape}, dtype={value.dtype})"
    if isinstance(value, (list, tuple)) and depth < 2:
        inner = ", ".join(_describe(v, depth + 1) for v in value[:6])
        more = ", ..." if len(value) > 6 else ""
        return f"[{inner}{more}]" if isinstance(value, list) else f"({inner}{more})"
    text = repr(value)
    return text if len(text) <= 120 else text[:117] + "..."


def _snapshot(value):
    if isinstance(value, np.ndarray):
        return value.copy()
    if isinstance(value, (list, tuple, dict)):
        try:
            return copy.deepcopy(value)
        except Exception:  # noqa: BLE001 - uncopyable garbage: not compared
            return None
    return value


def _equal(a, b):
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        if not (isinstance(a, np.ndarray) and isinstance(b, np.ndarray)):
            return False
        if a.shape != b.shape or a.dtype != b.dtype:
            return False
        if a.dtype.kind in "fc":
            return bool(np.array_equal(a, b, equal_nan=True))
        if a.dtype.kind == "O":
            return all(_equal(x, y) for x, y in zip(a.flat, b.flat))
        return bool(np.array_equal(a, b))
    if isinstance(a, (list, tuple)):
        return (type(a) is type(b) and len(a) == len(b)
                and all(_equal(x, y) for x, y in zip(a, b)))
    if isinstance(a, dict):
        return isinstance(b, dict) and a.keys() == b.keys() and all(
            _equal(a[k], b[k]) for k in a)
    if isinstance(a, float) and isinstance(b, float) and a != a and b != b:
        return True
    if a is b:
        return True
    if type(a) is type(b) and type(a).__eq__ is object.__eq__:
        return True                                     # an opaque object and its deepcopy
    try:
        return bool(a == b)
    except Exception:  # noqa: BLE001
        return False


def _nonfinite(value, path="result"):
    """Where ``value`` holds a non-finite or non-numeric array/float ("" when finite)."""
    if isinstance(value, np.ndarray):
        if value.dtype.kind not in "biuf":
            return f"{path} has dtype {value.dtype}"
        if value.dtype.kind == "f" and not np.isfinite(value).all():
            return f"{path} contains NaN/inf"
        return ""
    if isinstance(value, (float, np.floating)):
        return "" if np.isfinite(value) else f"{path} is {value!r}"
    if isinstance(value, (list, tuple)):
        for index, item in enumerate(value):
            problem = _nonfinite(item, f"{path}[{index}]")
            if problem:
                return problem
        return ""
    for attr in ("cell", "uv", "segment", "d", "r"):          # bindings
        if hasattr(value, attr) and isinstance(getattr(value, attr), np.ndarray):
            problem = _nonfinite(getattr(value, attr), f"{path}.{attr}")
            if problem:
                return problem
    return ""


class Failure(Exception):
    pass


def run_case(name, seed, fn, args, kwargs=None, check=None, finite=True):
    """Call ``fn(*args, **kwargs)`` under the contract; return (ok, result) or raise Failure.

    ``ok`` is False when it raised ValueError. ``check(result, args, kwargs)`` returns an
    error string for a wrong shape/dtype ("" or None when fine).
    """
    kwargs = kwargs or {}
    before = ([_snapshot(a) for a in args], {k: _snapshot(v) for k, v in kwargs.items()})

    def where():
        shown = ", ".join([_describe(a) for a in args]
                          + [f"{k}={_describe(v)}" for k, v in kwargs.items()])
        return f"{name} (MORPH_FUZZ case seed {seed}): {name}({shown})"

    start = time.perf_counter()
    ok, result = True, None
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            result = fn(*args, **kwargs)
    except ValueError as exc:
        ok = False
        if not str(exc).strip():
            raise Failure(f"{where()}\n  ValueError without a message")
    except Failure:
        raise
    except BaseException as exc:  # noqa: BLE001 - the contract forbids any other type
        if isinstance(exc, KeyboardInterrupt):
            raise
        raise Failure(f"{where()}\n  raised {type(exc).__name__}: {exc}") from exc
    elapsed = time.perf_counter() - start
    if elapsed > TIME_LIMIT:
        raise Failure(f"{where()}\n  took {elapsed:.1f} s (limit {TIME_LIMIT} s)")
    for label, old, new in ([(f"argument {i}", o, a) for i, (o, a) in
                             enumerate(zip(before[0], args))]
                            + [(f"keyword {k}", before[1][k], kwargs[k]) for k in kwargs]):
        if old is None and new is not None and isinstance(new, (list, tuple, dict)):
            continue                                    # uncopyable, not compared
        if not _equal(old, new):
            raise Failure(f"{where()}\n  mutated its {label}")
    if ok:
        if finite:
            problem = _nonfinite(result)
            if problem:
                raise Failure(f"{where()}\n  returned a non-finite result: {problem}")
        if check is not None:
            problem = check(result, args, kwargs)
            if problem:
                raise Failure(f"{where()}\n  returned a wrong result: {problem}")
    return ok, result


# ------------------------------------------------------------------------------ shape checks

def _rows(a):
    try:
        return len(a)
    except TypeError:
        return None


def same_points(result, args, kwargs):
    co = np.asarray(args[0])
    if not isinstance(result, np.ndarray) or result.shape != co.shape:
        return f"expected shape {co.shape}, got {getattr(result, 'shape', type(result))}"
    want = co.dtype if co.dtype.kind == "f" else np.float64
    if result.dtype != want:
        return f"expected dtype {want}, got {result.dtype}"
    return ""


def shape_is(*shape, dtype=None):
    def check(result, args, kwargs):
        if not isinstance(result, np.ndarray):
            return f"not an ndarray: {type(result).__name__}"
        if len(result.shape) != len(shape) or any(
                s is not None and s != r for s, r in zip(shape, result.shape)):
            return f"expected shape {shape}, got {result.shape}"
        if dtype is not None and result.dtype != dtype:
            return f"expected dtype {dtype}, got {result.dtype}"
        return ""
    return check


def n_by_3(result, args, kwargs):
    return shape_is(_rows(args[0]), 3, dtype=np.float64)(result, args, kwargs)


def mesh_result(result, args, kwargs):
    if not (isinstance(result, tuple) and len(result) == 2):
        return f"expected (vertices, faces), got {type(result).__name__}"
    v, f = result
    if not (isinstance(v, np.ndarray) and v.ndim == 2 and v.shape[1] == 3
            and v.dtype == np.float64):
        return f"vertices: {getattr(v, 'shape', None)} {getattr(v, 'dtype', None)}"
    if not (isinstance(f, np.ndarray) and f.ndim == 2 and f.shape[1] == 3 and f.dtype.kind == "i"):
        return f"faces: {getattr(f, 'shape', None)} {getattr(f, 'dtype', None)}"
    if f.size and (f.min() < 0 or f.max() >= len(v)):
        return "faces index outside the vertices"
    return ""


# ------------------------------------------------------------------------------ cases

def _fn_field(g):
    """A matrix-field callback for global_deform.matrix_field."""
    kind = int(g.rng.integers(9))
    if kind == 0:
        return lambda co: np.eye(3)
    if kind == 1:
        return lambda co: np.tile(np.eye(3), (len(co), 1, 1)) * (1 + co[:, :1, None])
    if kind == 2:
        return lambda co: np.full((3, 3), np.nan)
    if kind == 3:
        return lambda co: np.zeros((len(co) + 1, 3, 3))
    if kind == 4:
        return lambda co: 1 / 0
    if kind == 5:
        return lambda co: "matrix"
    if kind == 6:
        return lambda co: np.eye(3, dtype=complex)
    if kind == 7:
        return lambda co: np.eye(3) * 1e300
    return g.garbage()


_EXPR_SOURCES = [
    "x", "x*y+z", "sin(x)*t", "x**2", "10**10**10", "1/0", "log(x)", "sqrt(-1)", "x % 0",
    "clip(x, 0, 1)", "arctan2(y, x)", "a*x", "", "x +", "__import__('os')", "x.real",
    "lambda: 1", "(" * 60 + "x" + ")" * 60, "+".join(["x"] * 400), "x" * 2000, "1e309",
    "True", "'s'", "x if y else z", "[x]", "abs()", "sin(x, y)", "exp(1000)", "x@y",
    "pi*e", "-x", "2j", "hypot(x, y)", "minimum(x)", "floor(x)//2", "x < y", "maximum(x, t)",
]


def _matrix_entries(g):
    r = g.rng
    kind = int(r.integers(6))
    if kind == 0:
        return ["1", "0", "0", "0", "1", "0", "0", "0", "1"]
    if kind == 1:
        return [g.pick(_EXPR_SOURCES) for _ in range(9)]
    if kind == 2:
        return [["cos(t*z)", "-sin(t*z)", "0"], ["sin(t*z)", "cos(t*z)", "0"], ["0", "0", "1"]]
    if kind == 3:
        return [g.pick(["x", "1", "a", "y*z"]) for _ in range(int(r.integers(0, 12)))]
    if kind == 4:
        return g.garbage()
    return ["x"] * 8 + [g.garbage()]


def case_taper(g):
    return (g.points(),), dict(axis=g.integer(0, 2), start_scale=g.scalar(),
                               end_scale=g.scalar(), limits=g.limits()), same_points


def case_twist(g):
    return (g.points(), g.scalar(-5, 5)), dict(axis=g.integer(0, 2),
                                                limits=g.limits()), same_points


def case_bend(g):
    return (g.points(), g.scalar(-3, 3)), dict(center=g.scalar(), limits=g.limits(),
                                                axis=g.integer(0, 2),
                                                direction=g.integer(0, 2)), same_points


def case_matrix_field(g):
    return (g.points(), _fn_field(g)), {}, same_points


def case_compile_expression(g):
    src = g.pick(_EXPR_SOURCES) if g.p(0.9) else g.garbage()
    variables = ("x", "y", "z", "t") if g.p(0.7) else g.pick(
        [("x",), ("a", "x"), (), ("x", "x"), ("sin",), ("1x",), "xyz", None, ("pi",), [1]])
    return (src, variables), {}, None


def call_expression(src, variables, values):
    e = expr.compile_expression(src, variables)
    return e(**values)


def case_expression_call(g):
    src = g.pick(["x", "x*y+z", "sin(x)*t", "x**2", "1/x", "log(x)", "clip(x, y, z)",
                  "arctan2(y, x)", "exp(x)"])
    values = {}
    for name in ("x", "y", "z", "t"):
        if g.p(0.9):
            n = int(g.rng.integers(0, 5))
            values[name] = g.pick([g.rng.standard_normal(n), 1.0, g.garbage(),
                                   g.array((n,)), g.rng.standard_normal((2, n))])
    if g.p(0.1):
        values["bogus"] = 1.0
    return (src, ("x", "y", "z", "t"), values), {}, None


def case_compile_matrix(g):
    variables = ("x", "y", "z", "t") if g.p(0.8) else g.pick(
        [("x", "y", "z", "t", "a"), ("x", "y"), None, "xyzt", ("x", "y", "z", 1)])
    return (_matrix_entries(g), variables), {}, None


def call_matrix(entries, co, t, params):
    m = expr.compile_matrix(entries, ("x", "y", "z", "t", "a"))
    return m(co, t, **params)


def case_matrix_call(g):
    entries = g.pick([["cos(t*z)", "-sin(t*z)", "0", "sin(t*z)", "cos(t*z)", "0", "0", "0", "1"],
                      ["a*x", "1", "0", "0", "1", "0", "0", "0", "1"],
                      ["1/x", "log(y)", "exp(z)", "0", "1", "0", "0", "0", "1"]])
    params = {}
    if g.p(0.6):
        params["a"] = g.pick([1.0, g.garbage(), g.rng.standard_normal(3), np.arange(3)])
    if g.p(0.1):
        params[g.pick(["b", "x"])] = 1.0
    return (entries, g.points(), g.scalar(), params), {}, None


def case_falloff(g):
    i = g.pick([g.rng.integers(-1, 6, int(g.rng.integers(0, 6))), g.array((3,)),
                g.scalar(-1, 6), g.array((2, 2)), g.garbage()])
    return (i, g.scalar(0, 6), g.scalar(-4, 4)), {}, None


def case_pull_weights(g):
    d = g.pick([g.rng.integers(-1, 6, int(g.rng.integers(0, 6))).astype(float),
                g.array((4,)), g.garbage(), g.array((2, 2))])
    return (d, g.scalar(0, 6), g.scalar(-4, 4)), {}, None


def case_hop_distance(g):
    n = g.integer(0, 8)
    nn = n if type(n) is int and 0 <= n < 100 else 5
    mh = None if g.p(0.5) else g.scalar(0, 4)
    return (g.edges(nn), n, g.seeds(nn)), dict(max_hops=mh), None


def case_distance(g):
    co = g.points()
    n = _rows(co) if isinstance(co, (np.ndarray, list)) else 4
    n = n if isinstance(n, int) else 4
    metric = g.pick(list(warp.METRICS)) if g.p(0.9) else g.garbage()
    ms = None if g.p(0.5) else g.scalar(0, 4)
    return (co, g.edges(n), g.seeds(n)), dict(metric=metric, max_steps=ms), None


def case_pull(g):
    co = g.points()
    n = _rows(co) if isinstance(co, (np.ndarray, list)) else 4
    n = n if isinstance(n, int) else 4
    disp = g.vec() if g.p(0.7) else g.points()
    metric = g.pick(list(warp.METRICS)) if g.p(0.9) else g.garbage()
    return (co, g.edges(n), g.seeds(n), disp, g.scalar(0, 6), g.scalar(-3, 3)), \
        dict(metric=metric), same_points


def case_euclidean_distance(g):
    co = g.points()
    n = _rows(co) if isinstance(co, (np.ndarray, list)) else 4
    return (co, g.seeds(n if isinstance(n, int) else 4)), {}, None


def case_edge_length_distance(g):
    co = g.points()
    n = _rows(co) if isinstance(co, (np.ndarray, list)) else 4
    n = n if isinstance(n, int) else 4
    return (co, g.edges(n), g.seeds(n)), dict(max_distance=None if g.p(0.5)
                                              else g.scalar(0, 4)), None


def case_mean_edge_length(g):
    co = g.points()
    n = _rows(co) if isinstance(co, (np.ndarray, list)) else 4
    return (co, g.edges(n if isinstance(n, int) else 4)), {}, None


def case_local_coords(g):
    return (g.points(), *g.box()), {}, n_by_3


def _valid_degrees(degrees):
    return (isinstance(degrees, tuple) and len(degrees) == 3
            and all(type(d) is int and 1 <= d <= 16 for d in degrees))


def case_lattice_points(g):
    return (*g.box(), g.integer(1, 16), g.integer(1, 4), g.integer(1, 4)), {}, None


def case_bernstein(g):
    t = g.pick([g.rng.random(int(g.rng.integers(0, 6))), g.scalar(-1, 2), g.array((3,)),
                g.array((2, 2)), g.garbage(), np.array([-1e300, 1e300])])
    return (g.integer(1, 16), t), {}, None


def case_deform(g):
    degrees = g.degrees()
    stu = g.points() if g.p(0.8) else g.rng.random((4, 3))
    return (stu, g.control_points(degrees)), {}, n_by_3


def case_apply(g):
    degrees = g.degrees()
    outside = g.pick(["KEEP", "FALLOFF"]) if g.p(0.9) else g.garbage()
    return (g.points(), *g.box(), g.control_points(degrees)), \
        dict(outside=outside, falloff=g.scalar(0, 2)), n_by_3


def make_ffd(points, box, degrees, outside, falloff, dtype):
    return ffd.FFD(points, *box, degrees, outside=outside, falloff=falloff, dtype=dtype)


def case_ffd(g):
    outside = g.pick(["KEEP", "FALLOFF"]) if g.p(0.9) else g.garbage()
    dtype = g.pick([np.float32, np.float64]) if g.p(0.9) else g.pick(
        [np.int64, complex, None, "float64", object, "bogus"])
    return (g.points(), g.box(), g.degrees(), outside, g.scalar(0, 2), dtype), {}, None


def _valid_ffd(g):
    box = g.box()
    if g.p(0.5):
        box = [np.zeros(3), np.eye(3)[0], np.eye(3)[1], np.eye(3)[2]]
    degrees = tuple(int(v) for v in g.rng.integers(1, 4, 3))
    pts = g.rng.uniform(-0.5, 1.5, (int(g.rng.integers(1, 7)), 3))
    for _ in range(5):
        try:
            return ffd.FFD(pts, *box, degrees, outside=g.pick(["KEEP", "FALLOFF"]),
                           falloff=float(g.rng.uniform(0, 1)),
                           dtype=g.pick([np.float32, np.float64])), degrees, len(pts)
        except ValueError:
            box = [np.zeros(3), np.eye(3)[0], np.eye(3)[1], np.eye(3)[2]]
    raise AssertionError("could not build a valid FFD")


def case_ffd_deform(g):
    binding, degrees, _ = _valid_ffd(g)
    cp = g.control_points(degrees)
    return (binding.deform, cp), {}, None


def call_method(method, *args):
    return method(*args)


def case_drag_points(g):
    binding, degrees, n = _valid_ffd(g)
    k = int(g.rng.integers(0, n + 2))
    indices = g.pick([g.rng.integers(0, n, k), g.rng.integers(-1, n + 2, k), g.garbage(),
                      np.zeros(k, bool), g.rng.integers(0, n, (k, 1)), [0, 0]])
    targets = g.pick([g.rng.standard_normal((k, 3)), g.array((k, 3)), g.garbage(),
                      g.rng.standard_normal((2, 3)) * g.scale()])
    if g.p(0.1):
        binding = g.garbage()
    return (binding, indices, targets, g.control_points(degrees)), {}, None


def case_resample(g):
    nd = g.degrees()
    return (g.control_points(g.degrees()), nd), dict(samples_per_degree=g.integer(1, 4)), None


def case_enforce_continuity(g):
    d = g.degrees()
    d = d if _valid_degrees(d) else (1, 2, 2)
    axis = g.integer(0, 2)
    ax = axis if type(axis) is int and 0 <= axis <= 2 else 0
    db = list(d)
    db[ax] = int(g.rng.integers(1, 4))
    a = g.control_points(d)
    b = g.control_points(tuple(db) if g.p(0.85) else g.degrees())
    keep = g.pick(["A", "B", "AVERAGE"]) if g.p(0.9) else g.garbage()
    lengths = (1.0, 1.0) if g.p(0.6) else g.pick([(g.scalar(0, 3), g.scalar(0, 3)),
                                                  g.garbage(), (0.0, 1.0), (1.0,)])
    return (a, b, axis, g.integer(0, 1)), dict(keep=keep, lengths=lengths), None


def case_continuity_jump(g):
    args, kw, _ = case_enforce_continuity(g)
    return args[:3], dict(lengths=kw["lengths"], samples=g.integer(2, 9)), None


def case_simulate_springs(g):
    f = int(g.rng.integers(1, 5))
    k = int(g.rng.integers(1, 4))
    targets = g.pick([g.rng.standard_normal((f, k, 3)), g.array((f, k, 3)), g.garbage(),
                      g.array((f, 3)), np.zeros((0, k, 3)), np.zeros((f, 0, 3))])
    kw = {}
    for name, lo, hi in (("mass", 0.1, 3), ("stiffness", 0, 100), ("damping", 0, 10)):
        if g.p(0.4):
            kw[name] = g.scalar(lo, hi)
    if g.p(0.3):
        kw["gravity"] = g.vec()
    if g.p(0.3):
        kw["substeps"] = g.integer(1, 8)
    if g.p(0.2):
        kw["initial"] = g.pick([g.rng.standard_normal((k, 3)), g.garbage(), g.array((k, 3))])
    return (targets, g.scalar(0, 0.2)), kw, None


def case_rest_grid(g):
    cell = g.scalar(0.1, 3) if g.p(0.6) else g.pick([g.vec(2), (1.0, 0.0), (1.0, -1.0)])
    counts = g.pick([(int(g.rng.integers(1, 6)), int(g.rng.integers(1, 6))), g.garbage(),
                     (0, 3), (2 ** 21, 2), (2 ** 20, 2 ** 20), (1.0, 2), (2,), (-1, 2),
                     (True, 2), np.array([3, 3])])
    return (g.vec(2), cell, counts), {}, None


def case_grid_bind(g):
    args, _, _ = case_rest_grid(g)
    return (g.points(dim=2),) + args, {}, None


def _grid_binding(g):
    counts = (int(g.rng.integers(1, 5)), int(g.rng.integers(1, 5)))
    pts = g.rng.uniform(-1, 6, (int(g.rng.integers(1, 6)), 2))
    return grid2d.bind(pts, (0.0, 0.0), 1.0, counts), counts


def case_grid_deform(g):
    binding, counts = _grid_binding(g)
    shape = (counts[0] + 1, counts[1] + 1, 2)
    grid = g.pick([grid2d.rest_grid((0, 0), 1.0, counts) + 0.1 * g.rng.standard_normal(shape),
                   g.array(shape), g.array((shape[0], shape[1] + 1, 2)), g.garbage(),
                   g.array((shape[0], shape[1], 3))])
    if g.p(0.1):
        binding = g.garbage()
    method = g.pick(list(grid2d.METHODS)) if g.p(0.9) else g.garbage()
    return (binding, grid), dict(method=method), None


def _polyline(g):
    r = g.rng
    m = int(r.integers(2, 6))
    base = np.cumsum(r.uniform(0.5, 2, (m, 2)) * [1, 0.3] + [[0, 0]], axis=0)
    if g.p(0.7):
        return base
    kind = int(r.integers(6))
    if kind == 0:
        base[1] = base[0]                              # zero-length segment
    elif kind == 1 and m >= 3:
        base[2] = base[0]                              # fold back
    elif kind == 2:
        return g.points(dim=2)
    elif kind == 3:
        return g.garbage()
    elif kind == 4:
        return base * g.scale()
    return base[:1]


def case_polyline_bind(g):
    return (g.points(dim=2), _polyline(g)), {}, None


def case_boundary_slopes(g):
    return (_polyline(g),), {}, None


def case_polyline_deform(g):
    line = _polyline(g)
    try:
        binding = polyline.bind(g.rng.standard_normal((4, 2)) * 3, line)
    except ValueError:
        line = np.array([[0.0, 0], [1, 0], [2, 1]])
        binding = polyline.bind(g.rng.standard_normal((4, 2)) * 3, line)
    # The candidates are made before one is picked; scaling a line that is huge already
    # overflows to inf on purpose (an input to fuzz), so that warning is the setup's own.
    with np.errstate(over="ignore", invalid="ignore"):
        moved = g.pick([np.asarray(line, float) + 0.1 * g.rng.standard_normal(np.shape(line)),
                        _polyline(g), np.asarray(line, float)[::-1].copy(), g.garbage(),
                        np.asarray(line, float) * 1e100])
    if g.p(0.1):
        binding = g.garbage()
    return (binding, moved), {}, None


def _targets_2d(g):
    r = g.rng
    k = int(r.integers(2, 7))
    base = r.uniform(-2, 2, (k, 2))
    if g.p(0.7):
        return base
    kind = int(r.integers(5))
    if kind == 0:
        base[1] = base[0]                              # duplicate target point
    elif kind == 1:
        base[:, 1] = 2.0 * base[:, 0]                  # collinear
    elif kind == 2:
        return g.points(dim=2)
    elif kind == 3:
        return g.garbage()
    return base * g.scale()


def case_triangulate(g):
    return (_targets_2d(g),), {}, None


def case_blend_weights(g):
    pts = _targets_2d(g)
    try:
        tris = blend_space.triangulate(pts)
    except ValueError:
        pts = np.array([[0.0, 0], [1, 0], [0, 1]])
        tris = blend_space.triangulate(pts)
    if g.p(0.1):
        tris = g.garbage()
    query = g.pick([g.vec(2), g.points(dim=2), g.garbage(), g.rng.standard_normal((3, 2)) * 1e9])
    return (pts, tris, query), {}, None


def case_blend_weights_1d(g):
    r = g.rng
    positions = g.pick([np.sort(r.uniform(-2, 2, int(r.integers(2, 6)))), g.garbage(),
                        np.array([0.0, 0.0]), r.uniform(-2, 2, 4)])
    return (positions, g.pick([g.scalar(), g.garbage(), r.standard_normal(3)])), {}, None


def case_blend_mix(g):
    co = g.points()
    n = np.shape(co)[0] if isinstance(co, np.ndarray) and co.ndim == 2 else 2
    k = int(g.rng.integers(1, 4))
    offsets = g.pick([g.rng.standard_normal((k, n, 3)), g.array((k, n, 3)), g.garbage(),
                      g.rng.standard_normal((k, n + 1, 3))])
    w = g.pick([g.rng.uniform(0, 1, k), g.garbage(), np.full(k, np.nan), g.rng.uniform(0, 1, k + 1)])
    return (co, offsets, w), {}, None


def _faces_only(g):
    return g.mesh()[1] if g.p(0.8) else g.pick([g.garbage(), g.edges(5), np.zeros((0, 3), int)])


def case_topo_faces(g):
    return (_faces_only(g),), {}, None


def case_topo_mesh(g):
    v, f = g.mesh()
    return (v, f), {}, None


def case_same_topology(g):
    fa = _faces_only(g)
    fb = fa if g.p(0.4) else _faces_only(g)
    kw = {}
    if g.p(0.5):
        kw = dict(vertex_count_a=g.integer(0, 10), vertex_count_b=g.integer(0, 10))
    return (fa, fb), kw, None


def case_interpolate_same(g):
    va, fa = g.mesh()
    vb = np.asarray(va) + 0.1 if g.p(0.6) and isinstance(va, np.ndarray) and va.dtype.kind in "iuf" \
        else g.mesh()[0]
    fb = fa if g.p(0.7) else g.mesh()[1]
    return (va, vb, fa, fb, g.scalar(0, 1)), {}, mesh_result


def case_kernel_point(g):
    return g.mesh(), {}, shape_is(3, dtype=np.float64)


def case_is_star_shaped(g):
    v, f = g.mesh()
    return (v, f, g.vec()), {}, None


def case_sphere_directions(g):
    return (g.integer(0, 3),), {}, None


def case_ray_mesh_hits(g):
    v, f = g.mesh()
    k = int(g.rng.integers(0, 6))
    dirs = g.pick([g.rng.standard_normal((k, 3)), g.array((k, 3)), np.zeros((k, 3)),
                   g.garbage(), g.array((k, 2))])
    origin = np.mean(np.asarray(v, float), axis=0) if g.p(0.5) and isinstance(v, np.ndarray) \
        and v.ndim == 2 and v.shape[1:] == (3,) and v.dtype.kind in "iuf" and len(v) \
        else g.vec()
    return (v, f, origin, dirs), {}, None


def case_star_morph(g):
    va, fa = g.mesh()
    vb, fb = g.mesh()
    kw = dict(subdivisions=g.integer(0, 2))
    if g.p(0.2):
        kw["centre_a"] = g.vec()
    if g.p(0.2):
        kw["centre_b"] = g.vec()
    return (va, fa, vb, fb, g.scalar(0, 1)), kw, mesh_result


def case_sphere_map(g):
    v, f = g.mesh()
    method = g.pick(list(sphere.METHODS)) if g.p(0.9) else g.garbage()
    kw = {"method": method}
    if g.p(0.2) and method in ("auto", "polar", "tutte"):
        kw["rounds"] = g.pick([0, 1, 2, -1, g.garbage()])
    if g.p(0.2):
        kw["relax"] = g.pick([0, 3, -2, g.garbage()])
    return (v, f), kw, n_by_3


def _sphere_of(g):
    """A tiny mesh and its central projection (fold-free for the convex ones), sometimes
    broken."""
    v, f = g.pick(MESHES)
    v = np.asarray(v, float)
    s = (v - v.mean(0)) / np.linalg.norm(v - v.mean(0), axis=1, keepdims=True)
    if g.p(0.2):
        s = g.pick([g.garbage(), s[:-1], s * 2.0, s[:, :2], -s])
    return v, f, s


def case_fold_overs(g):
    v, f, s = _sphere_of(g)
    return (s, f if g.p(0.9) else g.garbage()), {}, None


def case_area_ratios(g):
    v, f, s = _sphere_of(g)
    return (s, f if g.p(0.9) else g.garbage()), {}, None


def case_align_features(g):
    va, fa, sa = _sphere_of(g)
    vb, fb, sb = _sphere_of(g)
    n = min(len(np.atleast_1d(sa)), len(np.atleast_1d(sb)))
    pairs = g.pick([np.array([[0, 0]]), np.array([[0, 1], [2, 3]]), g.garbage(),
                    np.array([[0, n + 5]]), np.array([[0, 0], [0, 1]]), np.zeros((0, 2), int)])
    kw = {"faces_a": fa} if g.p(0.5) else {}
    return (sa, sb, pairs), kw, None


def case_common_topology(g):
    va, fa, sa = _sphere_of(g)
    vb, fb, sb = _sphere_of(g)
    return (va, fa, sa, vb, fb, sb), {}, None


def case_sphere_morph(g):
    va, fa = g.mesh()
    vb, fb = g.mesh()
    kw = {}
    if g.p(0.3):
        kw["mapping"] = g.pick(list(sphere.METHODS) + [g.garbage()])
    if g.p(0.2):
        kw["features"] = g.pick([[[0, 0]], g.garbage(), [[0, 99]]])
    return (va, fa, vb, fb, g.scalar(0, 1)), kw, mesh_result


def case_principal_axis(g):
    return (g.mesh()[0] if g.p(0.6) else g.points(),), {}, None


def case_axial_morph(g):
    va, fa = g.mesh()
    vb, fb = g.mesh()
    kw = dict(slices=g.integer(2, 6), rays=g.integer(3, 8))
    if g.p(0.2):
        kw["margin"] = g.scalar(0, 0.4)
    if g.p(0.15):
        kw["axis_a"] = g.pick([(np.zeros(3), np.array([0, 0, 1.0])), g.garbage(),
                               (np.zeros(3), np.zeros(3)), (g.vec(), g.vec())])
    if g.p(0.15):
        kw["reference"] = g.vec()
    return (va, fa, vb, fb, g.scalar(0, 1)), kw, mesh_result


# name, callable, case builder, cases (default run), whether a result must be finite
FUNCTIONS = [
    ("taper", global_deform.taper, case_taper, 200, True),
    ("twist", global_deform.twist, case_twist, 200, True),
    ("bend", global_deform.bend, case_bend, 250, True),
    ("matrix_field", global_deform.matrix_field, case_matrix_field, 150, True),
    ("compile_expression", expr.compile_expression, case_compile_expression, 200, True),
    ("Expression.__call__", call_expression, case_expression_call, 200, False),
    ("compile_matrix", expr.compile_matrix, case_compile_matrix, 150, True),
    ("MatrixExpression.__call__", call_matrix, case_matrix_call, 150, False),
    ("falloff", warp.falloff, case_falloff, 200, True),
    ("pull_weights", warp.pull_weights, case_pull_weights, 150, True),
    ("hop_distance", warp.hop_distance, case_hop_distance, 200, True),
    ("distance", warp.distance, case_distance, 200, True),
    ("edge_length_distance", warp.edge_length_distance, case_edge_length_distance, 100, True),
    ("euclidean_distance", warp.euclidean_distance, case_euclidean_distance, 100, True),
    ("mean_edge_length", warp.mean_edge_length, case_mean_edge_length, 100, True),
    ("pull", warp.pull, case_pull, 200, True),
    ("local_coords", ffd.local_coords, case_local_coords, 200, True),
    ("lattice_points", ffd.lattice_points, case_lattice_points, 150, True),
    ("bernstein", ffd.bernstein, case_bernstein, 150, True),
    ("deform", ffd.deform, case_deform, 200, True),
    ("apply", ffd.apply, case_apply, 150, True),
    ("FFD", make_ffd, case_ffd, 200, True),
    ("FFD.deform", call_method, case_ffd_deform, 150, True),
    ("drag_points", ffd.drag_points, case_drag_points, 150, True),
    ("resample", ffd.resample, case_resample, 100, True),
    ("enforce_continuity", ffd.enforce_continuity, case_enforce_continuity, 150, True),
    ("continuity_jump", ffd.continuity_jump, case_continuity_jump, 150, True),
    ("simulate_springs", ffd.simulate_springs, case_simulate_springs, 150, True),
    ("grid2d.rest_grid", grid2d.rest_grid, case_rest_grid, 150, True),
    ("grid2d.bind", grid2d.bind, case_grid_bind, 150, True),
    ("grid2d.deform", grid2d.deform, case_grid_deform, 150, True),
    ("polyline.boundary_slopes", polyline.boundary_slopes, case_boundary_slopes, 100, True),
    ("polyline.bind", polyline.bind, case_polyline_bind, 150, True),
    ("polyline.deform", polyline.deform, case_polyline_deform, 150, True),
    ("blend_space.triangulate", blend_space.triangulate, case_triangulate, 150, True),
    ("blend_space.weights", blend_space.weights, case_blend_weights, 150, True),
    ("blend_space.weights_1d", blend_space.weights_1d, case_blend_weights_1d, 100, True),
    ("blend_space.mix", blend_space.mix, case_blend_mix, 100, True),
    ("topology.edges", topology.edges, case_topo_faces, 100, True),
    ("boundary_edge_count", topology.boundary_edge_count, case_topo_faces, 80, True),
    ("nonmanifold_edge_count", topology.nonmanifold_edge_count, case_topo_faces, 80, True),
    ("nonmanifold_vertex_count", topology.nonmanifold_vertex_count, case_topo_faces, 80, True),
    ("connected_components", topology.connected_components, case_topo_mesh, 80, True),
    ("euler_characteristic", topology.euler_characteristic, case_topo_mesh, 80, True),
    ("genus", topology.genus, case_topo_mesh, 100, True),
    ("validate_closed_genus0", topology.validate_closed_genus0, case_topo_mesh, 80, True),
    ("same_topology", same.same_topology, case_same_topology, 100, True),
    ("interpolate_same", same.interpolate_same, case_interpolate_same, 100, True),
    ("kernel_point", star.kernel_point, case_kernel_point, 120, True),
    ("is_star_shaped", star.is_star_shaped, case_is_star_shaped, 80, True),
    ("sphere_directions", star.sphere_directions, case_sphere_directions, 40, True),
    ("ray_mesh_hits", star.ray_mesh_hits, case_ray_mesh_hits, 120, True),
    ("star_morph", star.star_morph, case_star_morph, 60, True),
    ("principal_axis", axial.principal_axis, case_principal_axis, 80, True),
    ("axial_morph", axial.axial_morph, case_axial_morph, 60, True),
    ("sphere_map", sphere.sphere_map, case_sphere_map, 100, True),
    ("fold_overs", sphere.fold_overs, case_fold_overs, 80, True),
    ("area_ratios", sphere.area_ratios, case_area_ratios, 80, True),
    ("align_features", sphere.align_features, case_align_features, 80, True),
    ("common_topology", overlay.common_topology, case_common_topology, 80, True),
    ("sphere_morph", spherical.sphere_morph, case_sphere_morph, 60, True),
]


def case_seed(index, number):
    return BASE_SEED + 1_000_003 * index + number


def replay(name, seed):
    """Rebuild and run one case: ``replay("taper", 123)`` (raises Failure on a violation)."""
    for index, (fname, fn, builder, _, finite) in enumerate(FUNCTIONS):
        if fname == name:
            args, kwargs, check = builder(Gen(seed))
            return run_case(name, seed, fn, args, kwargs, check, finite)
    raise KeyError(name)


class TestFuzzContract(unittest.TestCase):
    """Every public core function returns a finite result or raises ValueError."""

    maxDiff = None

    def _fuzz(self, index):
        name, fn, builder, cases, finite = FUNCTIONS[index]
        failures = []
        accepted = 0
        for number in range(cases * MULTIPLIER):
            seed = case_seed(index, number)
            args, kwargs, check = builder(Gen(seed))
            try:
                ok, _ = run_case(name, seed, fn, args, kwargs, check, finite)
                accepted += ok
            except Failure as exc:
                failures.append(str(exc))
                if len(failures) >= 5:
                    break
        if failures:
            self.fail(f"{len(failures)} contract violation(s) of {name}:\n"
                      + "\n".join(failures))
        return accepted


def _make_test(index):
    def test(self):
        self._fuzz(index)
    test.__name__ = f"test_{index:02d}_{FUNCTIONS[index][0].replace('.', '_')}"
    test.__doc__ = f"fuzz {FUNCTIONS[index][0]} ({FUNCTIONS[index][3]} x {MULTIPLIER} cases)"
    return test


for _index in range(len(FUNCTIONS)):
    _t = _make_test(_index)
    setattr(TestFuzzContract, _t.__name__, _t)
del _index, _t


if __name__ == "__main__":
    unittest.main()
