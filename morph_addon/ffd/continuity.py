# SPDX-License-Identifier: GPL-3.0-or-later
"""Continuity between adjacent FFD blocks (techniques §5, "Continuity").

Like Bezier patches, two FFD blocks sharing a face are joined C0 (shared face layer of control
points) or C1 (matching first derivatives per world unit across the face).
"""

import numbers

import numpy as np

from .. import _validate
from ._checks import _MAX_SAMPLES, _control_points, _finite_result, _lengths
from .volume import _derivative, _evaluate

def _pair(A, B, axis, func):
    ax = _validate.axis_index(axis, func)
    a = _control_points(A, func, "A")
    b = _control_points(B, func, "B")
    others = [k for k in range(3) if k != ax]
    if [a.shape[k] for k in others] != [b.shape[k] for k in others]:
        _validate.fail(
            func,
            f"A and B must have the same degrees on the common face (axes {others}), got "
            f"A {a.shape[:3]} and B {b.shape[:3]}",
        )
    return a, b, ax


def enforce_continuity(A, B, axis, order, keep="A", lengths=(1.0, 1.0)):
    """Join two adjacent FFD blocks with C0 or C1 continuity across their face (techniques §5).

    ``A`` ``(lA+1, mA+1, nA+1, 3)`` and ``B`` meet across a face perpendicular to ``axis``:
    A's last layer of control points along ``axis`` is the common face with B's first layer
    (the two other degrees must match). Writing ``A[i]``/``B[i]`` for the layers along
    ``axis``, ``lA``/``lB`` for the degrees along it and ``hA, hB = lengths`` for the blocks'
    edge lengths along it (world units per unit parameter):

    * ``order=0`` (C0): ``keep="A"``: ``B[0] := A[-1]``; ``"B"``: ``A[-1] := B[0]``;
      ``"AVERAGE"``: both ``:= (A[-1] + B[0]) / 2``.
    * ``order=1`` (C1): C0, plus equal first derivatives per world unit across the face,
      ``lA (A[-1] - A[-2]) / hA = lB (B[1] - B[0]) / hB``, by moving the layer next to the
      face on the side not kept: ``keep="A"``: ``B[1] := B[0] + (lA/lB)(hB/hA)(A[-1] - A[-2])``;
      ``"B"``: ``A[-2] := A[-1] - (lB/lA)(hA/hB)(B[1] - B[0])``; ``"AVERAGE"``: the face is
      averaged and both neighbour layers are moved symmetrically to the mean derivative
      ``g = (lA (A[-1]-A[-2]) / hA + lB (B[1]-B[0]) / hB) / 2``: ``A[-2] := F - g hA / lA``,
      ``B[1] := F + g hB / lB``.

    Returns new float64 arrays ``(A2, B2)``. With degree 1 along ``axis`` the "neighbour
    layer" is the block's opposite face. Raises ValueError for mismatched face degrees,
    ``order`` not 0 or 1, an unknown ``keep`` or non-positive lengths.
    """
    func = "enforce_continuity"
    a, b, ax = _pair(A, B, axis, func)
    if (isinstance(order, (bool, np.bool_))
            or not isinstance(order, (numbers.Integral, np.integer))
            or int(order) not in (0, 1)):
        _validate.fail(func, f"order must be 0 (C0) or 1 (C1), got {order!r}")
    order = int(order)
    keep = _validate.choice(keep, ("A", "B", "AVERAGE"), func, "keep")
    h_a, h_b = _lengths(lengths, func)
    a2 = np.moveaxis(a.copy(), ax, 0)
    b2 = np.moveaxis(b.copy(), ax, 0)
    l_a, l_b = a2.shape[0] - 1, b2.shape[0] - 1
    if keep == "A":
        face = a2[-1].copy()
    elif keep == "B":
        face = b2[0].copy()
    else:
        face = 0.5 * (a2[-1] + b2[0])
    if order == 1:
        d_a = l_a * (a2[-1] - a2[-2]) / h_a
        d_b = l_b * (b2[1] - b2[0]) / h_b
        if keep == "A":
            b2[1] = face + (l_a / l_b) * (h_b / h_a) * (a2[-1] - a2[-2])
        elif keep == "B":
            a2[-2] = face - (l_b / l_a) * (h_a / h_b) * (b2[1] - b2[0])
        else:
            g = 0.5 * (d_a + d_b)
            a2[-2] = face - g * (h_a / l_a)
            b2[1] = face + g * (h_b / l_b)
    a2[-1] = face
    b2[0] = face
    return (np.ascontiguousarray(np.moveaxis(a2, 0, ax)),
            np.ascontiguousarray(np.moveaxis(b2, 0, ax)))


def continuity_jump(A, B, axis, lengths=(1.0, 1.0), samples=7):
    """Largest position and derivative jumps across two blocks' common face (techniques §5).

    On a ``samples x samples`` grid of the two face parameters in ``[0, 1]`` (A at parameter
    1 along ``axis``, B at 0; see :func:`enforce_continuity` for the layout) returns
    ``(max |X_A - X_B|, max |dX_A/dw - dX_B/dw|)`` as Python floats, where ``X`` is the
    Bernstein map of each block and ``dX/dw = (dX/dparam) / h`` the derivative per world
    unit along ``axis`` (``hA, hB = lengths``). The derivatives are ANALYTIC
    (:func:`derivative`: degree times the differenced control net), not finite differences.
    ``samples`` is an integer >= 2.
    """
    func = "continuity_jump"
    a, b, ax = _pair(A, B, axis, func)
    h_a, h_b = _lengths(lengths, func)
    q = _validate.count(samples, func, "samples")
    if q < 2:
        _validate.fail(func, f"samples must be >= 2, got {q}")
    if q > _MAX_SAMPLES:
        _validate.fail(func, f"samples must be <= {_MAX_SAMPLES}, got {q}")
    grid = np.linspace(0.0, 1.0, q)
    v, w = (g.ravel() for g in np.meshgrid(grid, grid, indexing="ij"))
    others = [k for k in range(3) if k != ax]
    stu_a = np.empty((v.size, 3))
    stu_a[:, others[0]] = v
    stu_a[:, others[1]] = w
    stu_b = stu_a.copy()
    stu_a[:, ax] = 1.0
    stu_b[:, ax] = 0.0
    with np.errstate(over="ignore", invalid="ignore"):       # overflow: checked below
        pos = np.linalg.norm(_evaluate(stu_a, a) - _evaluate(stu_b, b), axis=1).max()
        der = np.linalg.norm(_derivative(stu_a, a, ax) / h_a - _derivative(stu_b, b, ax) / h_b,
                             axis=1).max()
    _finite_result(np.array([pos, der]), func, "jumps")
    return float(pos), float(der)
