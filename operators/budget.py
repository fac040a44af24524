# SPDX-License-Identifier: GPL-3.0-or-later
"""Memory budgets: what one Morph operation may allocate before it starts.

Every large allocation Morph makes (a bake's shape keys, an FFD binding, a blend space's
target offsets, a morph's common mesh) is estimated first and refused above
``MEMORY_BUDGET`` with the size in the message, instead of running the machine out of
memory half way. The budget is a module constant (scripts may change it).
"""

import math

import numpy as np

#: bytes one operation may allocate (README, "Budgets")
MEMORY_BUDGET = 4 * 1024 ** 3


class OverBudget(Exception):
    """An operation would allocate more than ``MEMORY_BUDGET``; the message is for the user."""


def size_text(nbytes):
    """``1.2 GB``-style size (powers of 1024, as Blender shows memory)."""
    value = float(nbytes)
    for unit in ("bytes", "KB", "MB", "GB", "TB"):
        if value < 1024 or unit == "TB":
            return f"{value:.0f} {unit}" if unit == "bytes" else f"{value:.1f} {unit}"
        value /= 1024
    return f"{value:.1f} TB"


def check(nbytes, what, advice):
    """Raise ``OverBudget`` when ``nbytes`` exceeds the budget: "<what> needs about
    <size>, more than Morph's memory budget of <size>: <advice>"."""
    if not math.isfinite(nbytes) or nbytes > MEMORY_BUDGET:
        raise OverBudget(f"{what} needs about {size_text(nbytes)}, more than Morph's memory "
                         f"budget of {size_text(MEMORY_BUDGET)}: {advice}")


def ffd_binding_bytes(n_vertices, degrees):
    """Bytes of an FFD binding of ``n_vertices`` points to a lattice of ``degrees``
    (l, m, n), as the core allocates it (``ffd.binding_bytes`` when the core has it): the
    larger of its estimates for float32 points (the stack's, bound in the object's space) and
    float64 points (world space, for a falloff), the two ways the FFD kind binds."""
    from ..morph_addon import ffd
    estimate = getattr(ffd, "binding_bytes", None)
    if estimate is not None:
        n, degrees = int(n_vertices), tuple(int(d) for d in degrees)
        return max(int(estimate(n, degrees, points_dtype=dtype))
                   for dtype in (np.float32, np.float64))
    terms = 1
    for d in degrees:
        terms *= int(d) + 1
    # the tensor-product weights (float64) and the local coordinates
    return int(n_vertices) * (terms * 8 + 3 * 8 * 2)


def bake_bytes(n_vertices, frames):
    """Bytes a bake adds: one float32 key per frame, and Blender keeps an evaluated copy
    of the Key (measured: the peak grows by about twice the keys' size)."""
    return 2 * int(n_vertices) * 3 * 4 * int(frames)
