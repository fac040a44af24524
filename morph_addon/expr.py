# SPDX-License-Identifier: GPL-3.0-or-later
"""Safe compiler for user-written expressions, e.g. matrix-field entries (techniques §4).

Expressions come from .blend files that strangers share, so they are NEVER given to
``eval``/``exec``/``compile``. The source is parsed with ``ast.parse(source, mode="eval")``
and the tree is checked against a whitelist, then turned into a tree of Python closures that
evaluate with numpy float64 arithmetic (under ``np.errstate(all="ignore")``: overflow gives
inf, invalid operations NaN; there is no Python big-int arithmetic, so ``10**10**10`` is inf
at once and nothing can hang).

Allowed:

* numeric constants (int or float; not bool, complex or strings), used as float64;
* the variable names given (default ``x, y, z, t``) and the constants ``pi`` and ``e``;
* binary ``+ - * / ** %`` and unary ``+ -``;
* calls, by bare name, with positional arguments only, of
  ``sin cos tan arcsin arccos arctan sinh cosh tanh exp log log10 sqrt abs floor ceil sign
  radians degrees`` (one argument), ``arctan2 hypot minimum maximum`` (two) and
  ``clip`` (three: value, low, high).

Everything else is refused with a ValueError that names what was refused. Bounds: at most
1000 characters of source, AST depth at most 40, at most 500 AST nodes.
"""

import ast
import functools
import math

import numpy as np

from . import _validate

__all__ = [
    "Expression",
    "MatrixExpression",
    "compile_expression",
    "compile_matrix",
    "FUNCTIONS",
    "CONSTANTS",
    "MAX_SOURCE_LENGTH",
    "MAX_DEPTH",
    "MAX_NODES",
]

MAX_SOURCE_LENGTH = 1000
MAX_DEPTH = 40
MAX_NODES = 500

DEFAULT_VARIABLES = ("x", "y", "z", "t")


def _clip(a, lo, hi):
    return np.minimum(np.maximum(a, lo), hi)


# name -> (implementation, arity)
FUNCTIONS = {
    "sin": (np.sin, 1),
    "cos": (np.cos, 1),
    "tan": (np.tan, 1),
    "arcsin": (np.arcsin, 1),
    "arccos": (np.arccos, 1),
    "arctan": (np.arctan, 1),
    "sinh": (np.sinh, 1),
    "cosh": (np.cosh, 1),
    "tanh": (np.tanh, 1),
    "exp": (np.exp, 1),
    "log": (np.log, 1),
    "log10": (np.log10, 1),
    "sqrt": (np.sqrt, 1),
    "abs": (np.absolute, 1),
    "floor": (np.floor, 1),
    "ceil": (np.ceil, 1),
    "sign": (np.sign, 1),
    "radians": (np.radians, 1),
    "degrees": (np.degrees, 1),
    "arctan2": (np.arctan2, 2),
    "hypot": (np.hypot, 2),
    "minimum": (np.minimum, 2),
    "maximum": (np.maximum, 2),
    "clip": (_clip, 3),
}

CONSTANTS = {"pi": np.float64(math.pi), "e": np.float64(math.e)}

_BINOPS = {
    ast.Add: np.add,
    ast.Sub: np.subtract,
    ast.Mult: np.multiply,
    ast.Div: np.true_divide,
    ast.Pow: np.power,
    ast.Mod: np.mod,
}

_UNARYOPS = {ast.UAdd: np.positive, ast.USub: np.negative}

_OPERATOR_SYMBOLS = {
    "FloorDiv": "//",
    "MatMult": "@",
    "LShift": "<<",
    "RShift": ">>",
    "BitOr": "|",
    "BitXor": "^",
    "BitAnd": "&",
    "Not": "not",
    "Invert": "~",
}

_NODE_DESCRIPTIONS = {
    "Attribute": "attribute access is",
    "Subscript": "subscripts are",
    "Slice": "slices are",
    "Lambda": "lambda expressions are",
    "ListComp": "list comprehensions are",
    "SetComp": "set comprehensions are",
    "DictComp": "dict comprehensions are",
    "GeneratorExp": "generator expressions are",
    "Compare": "comparisons are",
    "BoolOp": "boolean operators (and/or) are",
    "IfExp": "conditional expressions are",
    "List": "lists are",
    "Tuple": "tuples are",
    "Set": "sets are",
    "Dict": "dicts are",
    "JoinedStr": "f-strings are",
    "FormattedValue": "f-strings are",
    "Starred": "starred arguments are",
    "NamedExpr": "assignment expressions (:=) are",
    "Await": "await is",
    "Yield": "yield is",
    "YieldFrom": "yield is",
}


class _Refused(ValueError):
    """Internal: an expression was refused; ``reason`` is the message without a prefix."""

    def __init__(self, reason):
        super().__init__(reason)
        self.reason = reason


def _not_allowed(node):
    """Refusal message for a syntax node outside the whitelist."""
    name = type(node).__name__
    return f"{_NODE_DESCRIPTIONS.get(name, f'{name} nodes are')} not allowed"


def _check_bounds(tree):
    """Depth and node-count limits, checked iteratively (no recursion on untrusted trees)."""
    nodes = 0
    stack = [(tree, 1)]
    while stack:
        node, depth = stack.pop()
        nodes += 1
        if nodes > MAX_NODES:
            raise _Refused(f"expression too large (more than {MAX_NODES} syntax nodes)")
        if depth > MAX_DEPTH:
            raise _Refused(f"expression nested too deeply (AST depth over {MAX_DEPTH})")
        stack.extend((child, depth + 1) for child in ast.iter_child_nodes(node))


def _constant(node):
    value = node.value
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        if isinstance(value, str):
            raise _Refused(f"string constants are not allowed ({value!r})")
        raise _Refused(f"constant {value!r} is not allowed (only int and float numbers)")
    try:
        number = float(value)
    except OverflowError:
        number = math.inf
    constant = np.float64(number)
    return lambda env: constant


def _name(node, variables, uses):
    name = node.id
    if name.startswith("__"):
        raise _Refused(f"name {name!r} is not allowed")
    if name in variables:
        uses.add(name)
        return lambda env: env[name]
    if name in CONSTANTS:
        constant = CONSTANTS[name]
        return lambda env: constant
    if name in FUNCTIONS:
        raise _Refused(f"function {name!r} must be called, as {name}(...)")
    raise _Refused(f"name {name!r} is not allowed")


def _call(node, variables, uses):
    func = node.func
    if not isinstance(func, ast.Name):
        if isinstance(func, ast.Attribute):
            raise _Refused(f"attribute access ('.{func.attr}') is not allowed")
        raise _Refused(f"only allowed functions called by bare name may be called "
                       f"({_not_allowed(func)})")
    name = func.id
    if name not in FUNCTIONS:
        raise _Refused(f"function {name!r} is not allowed")
    if node.keywords:
        raise _Refused(f"keyword arguments are not allowed (in call of {name!r})")
    for arg in node.args:
        if isinstance(arg, ast.Starred):
            raise _Refused(f"starred arguments are not allowed (in call of {name!r})")
    impl, arity = FUNCTIONS[name]
    if len(node.args) != arity:
        plural = "s" if arity != 1 else ""
        raise _Refused(f"function {name!r} takes {arity} argument{plural}, got {len(node.args)}")
    args = tuple(_build(arg, variables, uses) for arg in node.args)
    if arity == 1:
        (a,) = args
        return lambda env: impl(a(env))
    if arity == 2:
        a, b = args
        return lambda env: impl(a(env), b(env))
    a, b, c = args
    return lambda env: impl(a(env), b(env), c(env))


def _build(node, variables, uses):
    """Validate ``node`` and return a closure ``env -> float64 value``."""
    if isinstance(node, ast.Constant):
        return _constant(node)
    if isinstance(node, ast.Name):
        return _name(node, variables, uses)
    if isinstance(node, ast.BinOp):
        op = _BINOPS.get(type(node.op))
        if op is None:
            symbol = _OPERATOR_SYMBOLS.get(type(node.op).__name__, type(node.op).__name__)
            raise _Refused(f"operator {symbol!r} is not allowed")
        left = _build(node.left, variables, uses)
        right = _build(node.right, variables, uses)
        return lambda env: op(left(env), right(env))
    if isinstance(node, ast.UnaryOp):
        op = _UNARYOPS.get(type(node.op))
        if op is None:
            symbol = _OPERATOR_SYMBOLS.get(type(node.op).__name__, type(node.op).__name__)
            raise _Refused(f"operator {symbol!r} is not allowed")
        operand = _build(node.operand, variables, uses)
        return lambda env: op(operand(env))
    if isinstance(node, ast.Call):
        return _call(node, variables, uses)
    if isinstance(node, ast.Attribute):
        raise _Refused(f"attribute access ('.{node.attr}') is not allowed")
    raise _Refused(_not_allowed(node))


def _check_variables(variables, func):
    if isinstance(variables, str):
        variables = (variables,)
    try:
        variables = tuple(variables)
    except TypeError:
        _validate.fail(func, f"variables must be a sequence of names, got {variables!r}")
    for name in variables:
        if not isinstance(name, str) or not name.isidentifier():
            _validate.fail(func, f"variable {name!r} is not a valid identifier")
        if name.startswith("_"):
            _validate.fail(func, f"variable {name!r} must not start with an underscore")
        if name in CONSTANTS or name in FUNCTIONS:
            _validate.fail(func, f"variable {name!r} clashes with a built-in constant or function")
    if len(set(variables)) != len(variables):
        _validate.fail(func, f"variables contain duplicates: {variables!r}")
    return variables


@functools.lru_cache(maxsize=1024)
def _compile(source, variables):
    """Parse, bound-check and build an expression; raises _Refused. Cached by source."""
    if len(source) > MAX_SOURCE_LENGTH:
        raise _Refused(f"expression too long ({len(source)} characters, at most {MAX_SOURCE_LENGTH})")
    if not source.strip():
        raise _Refused("expression is empty")
    try:
        tree = ast.parse(source.strip(), mode="eval")  # " x" would be an indent error
    except SyntaxError as exc:
        raise _Refused(f"syntax error: {exc.msg or exc}") from None
    except ValueError as exc:  # e.g. null bytes in the source (Python < 3.12)
        raise _Refused(f"syntax error: {exc}") from None
    except (RecursionError, MemoryError):
        raise _Refused("expression too complex to parse") from None
    _check_bounds(tree)
    uses = set()
    fn = _build(tree.body, frozenset(variables), uses)
    return Expression(source, variables, frozenset(uses), fn, _token=_TOKEN)


_TOKEN = object()


class Expression:
    """A compiled, safe expression (e.g. one matrix-field entry of ``M(p)``, techniques §4);
    call it with keyword values for its variables.

    ``expr(x=..., y=...)`` evaluates in float64 (``np.errstate(all="ignore")``) and returns a
    NEW float64 ndarray with the broadcast shape of all the given values (0-d for scalars).
    Every variable the expression uses must be given; names that are not variables of the
    expression are refused; values must be finite real numbers or arrays.

    Attributes: ``source`` (the text), ``variables`` (the allowed names), ``uses`` (frozenset
    of the variable names that occur in it). Instances are immutable; build them with
    :func:`compile_expression`.
    """

    __slots__ = ("source", "variables", "uses", "_fn")

    def __init__(self, source, variables, uses, fn, _token=None):
        if _token is not _TOKEN:
            raise ValueError("Expression: use compile_expression() to build expressions")
        object.__setattr__(self, "source", source)
        object.__setattr__(self, "variables", variables)
        object.__setattr__(self, "uses", uses)
        object.__setattr__(self, "_fn", fn)

    def __setattr__(self, name, value):
        raise AttributeError("Expression is immutable")

    def __repr__(self):
        return f"Expression({self.source!r})"

    def __call__(self, **values):
        func = "Expression"
        env = {}
        for name, value in values.items():
            if name not in self.variables:
                _validate.fail(func, f"{name!r} is not a variable of {self.source!r} "
                                     f"(variables: {', '.join(self.variables)})")
            env[name] = _validate.finite_array(value, func, f"value of {name!r}")
        missing = sorted(self.uses - env.keys())
        if missing:
            _validate.fail(func, f"missing value for variable {missing[0]!r} in {self.source!r}")
        try:
            shape = np.broadcast(*env.values()).shape if env else ()
        except ValueError:
            shapes = ", ".join(f"{k}: {v.shape}" for k, v in env.items())
            _validate.fail(func, f"values do not broadcast together ({shapes})")
        with np.errstate(all="ignore"):
            result = self._fn(env)
        return np.array(np.broadcast_to(result, shape), dtype=np.float64)


def compile_expression(source, variables=DEFAULT_VARIABLES):
    """Compile ``source`` into a safe :class:`Expression` (techniques §4, matrix fields).

    See the module docstring for the accepted grammar. Raises ValueError naming what was
    refused, e.g. ``"compile_expression: name 'os' is not allowed"``. Results are cached
    (functools.lru_cache) by ``(source, variables)``.
    """
    func = "compile_expression"
    if not isinstance(source, str):
        _validate.fail(func, f"source must be a string, got {type(source).__name__}")
    variables = _check_variables(variables, func)
    try:
        return _compile(source, variables)
    except _Refused as exc:
        raise ValueError(f"{func}: {exc.reason}") from None


class MatrixExpression:
    """Nine compiled expressions ``m00 .. m22`` (row-major) forming a user matrix field
    ``M(p)`` for ``p' = M(p) p`` (techniques §4).

    ``mexpr(co, t=0.0)`` evaluates every entry with ``x, y, z = co[:, 0], co[:, 1], co[:, 2]``
    and the time ``t`` and returns a NEW float64 array of shape ``(N, 3, 3)``, ready for
    :func:`morph_addon.global_deform.matrix_field` (``p' = M(p) p``). Build with
    :func:`compile_matrix`.
    """

    __slots__ = ("entries", "variables", "_exprs")

    def __init__(self, exprs, variables, _token=None):
        if _token is not _TOKEN:
            raise ValueError("MatrixExpression: use compile_matrix() to build matrix fields")
        object.__setattr__(self, "_exprs", tuple(exprs))
        object.__setattr__(self, "entries", tuple(e.source for e in exprs))
        object.__setattr__(self, "variables", variables)

    def __setattr__(self, name, value):
        raise AttributeError("MatrixExpression is immutable")

    def __repr__(self):
        return f"MatrixExpression({self.entries!r})"

    @property
    def uses(self):
        """frozenset of the variable names used by any entry."""
        return frozenset().union(*(e.uses for e in self._exprs))

    @property
    def uses_time(self):
        """True when any entry uses ``t`` (the field must be re-evaluated when time changes)."""
        return "t" in self.uses

    def __call__(self, co, t=0.0, **params):
        func = "MatrixExpression"
        arr = _validate.points(co, func)
        t = _validate.finite_scalar(t, func, "t")
        p = _validate.as_f64(arr)
        n = p.shape[0]
        env = {"x": p[:, 0], "y": p[:, 1], "z": p[:, 2], "t": t}
        for name, value in params.items():
            if name in env or name not in self.variables:
                _validate.fail(func, f"unknown parameter {name!r} (variables: "
                                     f"{', '.join(self.variables)})")
            env[name] = value
        unbound = sorted(self.uses - set(env))
        if unbound:
            _validate.fail(func, f"no value given for {unbound[0]!r}")
        out = np.empty((n, 9), dtype=np.float64)
        for index, e in enumerate(self._exprs):
            out[:, index] = e(**{name: env[name] for name in e.uses})
        return out.reshape(n, 3, 3)


def _flatten_entries(entries, func):
    if isinstance(entries, (str, bytes)):
        _validate.fail(func, "entries must be 9 expression strings, not a single string")
    try:
        entries = list(entries)
    except TypeError:
        _validate.fail(func, f"entries must be 9 expression strings, got {type(entries).__name__}")
    if len(entries) == 3 and all(not isinstance(row, (str, bytes)) for row in entries):
        try:
            rows = [list(row) for row in entries]
        except TypeError:
            _validate.fail(func, "entries must be 9 strings or 3 rows of 3 strings")
        if any(len(row) != 3 for row in rows):
            _validate.fail(func, "entries must be 9 strings or 3 rows of 3 strings")
        entries = [entry for row in rows for entry in row]
    if len(entries) != 9:
        _validate.fail(func, f"entries must be 9 expression strings (m00..m22), got {len(entries)}")
    for index, entry in enumerate(entries):
        if not isinstance(entry, str):
            _validate.fail(func, f"matrix entry m{index // 3}{index % 3}: source must be a "
                                 f"string, got {type(entry).__name__}")
    return tuple(entries)


@functools.lru_cache(maxsize=256)
def _compile_matrix(entries, variables):
    exprs = []
    for index, source in enumerate(entries):
        try:
            exprs.append(_compile(source, variables))
        except _Refused as exc:
            raise _Refused(f"matrix entry m{index // 3}{index % 3}: {exc.reason}") from None
    return MatrixExpression(exprs, variables, _token=_TOKEN)


def compile_matrix(entries, variables=DEFAULT_VARIABLES):
    """Compile the nine entries (row-major ``m00, m01, ..., m22``; 3 rows of 3 also accepted)
    of a user matrix field ``M(p)`` for ``p' = M(p) p`` (techniques §4).

    ``variables`` are the names the entries may use: the point's ``x, y, z`` and the time
    ``t`` (bound by ``MatrixExpression(co, t)``), plus any extra parameter names (e.g. the
    Blender deformer's ``a, b, c``), passed by keyword when calling. ``x``, ``y`` and ``z``
    must be among them. Errors name the entry, e.g.
    ``"compile_matrix: matrix entry m12: name 'os' is not allowed"``. Cached by source strings.
    """
    func = "compile_matrix"
    flat = _flatten_entries(entries, func)
    variables = _check_variables(variables, func)
    missing = [v for v in ("x", "y", "z") if v not in variables]
    if missing:
        _validate.fail(func, f"variables must include the point coordinates x, y, z; "
                             f"{missing[0]!r} is missing from {variables!r}")
    try:
        return _compile_matrix(flat, variables)
    except _Refused as exc:
        raise ValueError(f"{func}: {exc.reason}") from None
