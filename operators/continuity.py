# SPDX-License-Identifier: GPL-3.0-or-later
"""Joined lattices (techniques §5, continuity): a lattice's partner is kept C0 or C1 across
their common face while either is edited or animated (the frame and depsgraph handlers
call ``keep_continuity``; the Join Lattices operator calls ``enforce`` once)."""

import numpy as np

from ..morph_addon import ffd
from . import lattice as lattices

AXIS_INDEX = {'X': 0, 'Y': 1, 'Z': 2}
#: lattice name -> why its continuity cannot be kept right now (the panel shows it)
continuity_problems = {}


def enforce(a, depsgraph=None):
    """Make ``a``'s partner continuous with ``a`` across their common face."""
    b = a.morph.continuity_partner
    if b is None:
        return
    axis = AXIS_INDEX[a.morph.continuity_axis]
    ma, pa, da = lattices.state(a, depsgraph)
    mb, pb, db = lattices.state(b, depsgraph)
    fa, fb = lattices.frame(ma, da), lattices.frame(mb, db)
    edge_a, edge_b = fa[1 + axis], fb[1 + axis]
    # A's far face must be B's near face.
    far_a = fa[0] + edge_a
    size = max(np.linalg.norm(edge_a), np.linalg.norm(edge_b))
    if np.linalg.norm(far_a - fb[0]) > 1e-4 * size:
        raise ValueError(f"'{a.name}' and '{b.name}' do not share a face along "
                         f"{a.morph.continuity_axis}: place '{b.name}' after '{a.name}' on that axis")
    others = [e for i, e in enumerate(fa[1:]) if i != axis]
    others_b = [e for i, e in enumerate(fb[1:]) if i != axis]
    corners_a = [far_a, far_a + others[0], far_a + others[1], far_a + others[0] + others[1]]
    corners_b = [fb[0], fb[0] + others_b[0], fb[0] + others_b[1],
                 fb[0] + others_b[0] + others_b[1]]
    if any(np.linalg.norm(p - q) > 1e-4 * size for p, q in zip(corners_a, corners_b)):
        raise ValueError(f"'{a.name}' and '{b.name}' do not share a face along "
                         f"{a.morph.continuity_axis}: their faces differ in size or orientation")
    wa, wb = lattices.to_world(ma, pa), lattices.to_world(mb, pb)
    order = 0 if a.morph.continuity_order == 'C0' else 1
    _, wb2 = ffd.enforce_continuity(wa, wb, axis, order, keep="A",
                                    lengths=(float(np.linalg.norm(edge_a)),
                                             float(np.linalg.norm(edge_b))))
    if not np.allclose(wb2, wb, rtol=0, atol=1e-9 * size):
        lattices.write_control_points_local(b.data, lattices.to_local(mb, wb2))




def keep_continuity(objects, edited=None, suspended=None):
    """Joined lattices among ``objects`` stay continuous; ``edited`` None: every joined
    pair (a frame change), else only pairs with a lattice in ``edited``. ``suspended``:
    a context manager that keeps Morph from re-evaluating while points are written."""
    for a in objects:
        partner = a.morph.continuity_partner if a.type == 'LATTICE' else None
        if partner is None or not a.morph.continuity_live:
            continue
        if edited is None or a in edited or partner in edited:
            with suspended():
                try:
                    enforce(a)
                    continuity_problems.pop(a.name, None)
                except (ValueError, lattices.LatticeError) as exc:
                    continuity_problems[a.name] = str(exc)   # shown in the panel
