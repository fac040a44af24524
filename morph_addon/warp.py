# SPDX-License-Identifier: GPL-3.0-or-later
"""Pulling seed vertices with attenuated displacement, "warp" (techniques §1).

The user moves the seed vertices by ``D``; every vertex moves by ``S(i) D`` where ``i`` is its
distance to the nearest seed (by default the minimum number of edges, the hop distance) and
``S`` is the falloff::

    S(i) = 1 - (i / (n + 1)) ** (k + 1)      for k >= 0
    S(i) = (1 - i / (n + 1)) ** (-k + 1)     for k < 0
    S(i) = 0                                 for i > n (and for unreachable vertices)

Distances are returned as arrays with ``-1`` marking "unreachable or beyond the limit".
Functions return NEW arrays and never modify their inputs; bad input raises ValueError.
"""

import heapq
import math

import numpy as np

from . import _validate

__all__ = [
    "METRICS",
    "falloff",
    "pull_weights",
    "hop_distance",
    "edge_length_distance",
    "euclidean_distance",
    "mean_edge_length",
    "distance",
    "displace",
    "Pull",
    "pull_bytes",
    "pull",
]

METRICS = ("HOPS", "GEODESIC", "EUCLIDEAN")

MAX_VERTEX_COUNT = 2 ** 27
"""Largest ``vertex_count`` of :func:`hop_distance` (its arrays are O(vertex_count))."""

# Frontier size below which a BFS level is expanded in plain Python (cheaper than a dozen
# numpy calls); keeps long thin graphs (paths: one level per vertex) fast.
_SMALL_FRONTIER = 48

# Budget (number of point-seed pairs) for one block of euclidean_distance.
_PAIR_BLOCK = 1 << 18


# --------------------------------------------------------------------------------- falloff

def _falloff(i, n, k):
    """S(i) for validated float64 ``i`` (any shape) and floats ``n >= 0``, ``k``."""
    out = np.zeros(i.shape, dtype=np.float64)
    inside = (i >= 0.0) & (i <= n)
    r = i[inside] / (n + 1.0)
    if k >= 0:
        out[inside] = 1.0 - r ** (k + 1.0)
    else:
        out[inside] = (1.0 - r) ** (1.0 - k)
    return out


def falloff(i, n, k):
    """Warp falloff ``S(i)`` (techniques §1), vectorised over ``i``.

    ``S(i) = 1 - (i/(n+1))**(k+1)`` for ``k >= 0``, ``S(i) = (1 - i/(n+1))**(-k+1)`` for
    ``k < 0``; ``S(i) = 0`` where ``i > n`` or ``i < 0`` (``-1`` marks unreachable vertices).
    ``S(0) = 1``; ``k = 0`` is linear in ``i``, ``k < 0`` elastic, ``k > 0`` rigid.

    ``i``: array-like of finite distances (any shape; a float64 array of that shape is
    returned). ``n``: reach, finite and ``>= 0``; ``k``: shape, finite. The source uses
    integers for ``n`` and ``k``; real values are accepted too.
    """
    func = "falloff"
    i = _validate.finite_array(i, func, "i")
    n = _validate.finite_scalar(n, func, "n", minimum=0.0)
    k = _validate.finite_scalar(k, func, "k")
    return _falloff(i, n, k)


def pull_weights(distance, n, k):
    """Per-vertex pull factor ``S(distance)`` (techniques §1), 0 where ``distance < 0``.

    Same formula as :func:`falloff`. Lets a caller cache :func:`distance` and re-apply
    ``co + pull_weights(d, n, k)[:, None] * D`` cheaply when only ``D`` changes.
    """
    func = "pull_weights"
    d = _validate.finite_array(distance, func, "distance")
    n = _validate.finite_scalar(n, func, "n", minimum=0.0)
    k = _validate.finite_scalar(k, func, "k")
    return _falloff(d, n, k)


# ------------------------------------------------------------------------------ adjacency

def _csr(edges, vertex_count):
    """Symmetric CSR adjacency: neighbours of v are ``nbr[offsets[v]:offsets[v + 1]]``.

    Also returns, for every CSR slot, the index of the edge it came from.
    """
    m = edges.shape[0]
    src = np.concatenate((edges[:, 0], edges[:, 1]))
    dst = np.concatenate((edges[:, 1], edges[:, 0]))
    order = np.argsort(src, kind="stable")
    nbr = dst[order]
    edge_id = order % m if m else order
    offsets = np.zeros(vertex_count + 1, dtype=np.int64)
    np.cumsum(np.bincount(src, minlength=vertex_count), out=offsets[1:])
    return offsets, nbr, edge_id


def _hop_distance(edges, vertex_count, seeds, limit):
    """Level-synchronous BFS; ``limit`` is None or an int max level. O(V + E)."""
    dist = np.full(vertex_count, -1, dtype=np.int64)
    if seeds.size == 0 or vertex_count == 0:
        return dist
    dist[seeds] = 0
    if edges.shape[0] == 0:
        return dist
    offsets, nbr, _ = _csr(edges, vertex_count)
    owner = np.empty(vertex_count, dtype=np.int64)
    lists = None
    frontier = seeds
    level = 0
    while frontier.size and (limit is None or level < limit):
        if frontier.size < _SMALL_FRONTIER:
            # Plain-Python expansion while the frontier stays small.
            if lists is None:
                lists = (offsets.tolist(), nbr.tolist())
            off, nb = lists
            fr = frontier.tolist()
            while fr and len(fr) < _SMALL_FRONTIER and (limit is None or level < limit):
                level += 1
                new = []
                for v in fr:
                    for w in nb[off[v]:off[v + 1]]:
                        if dist[w] < 0:
                            dist[w] = level
                            new.append(w)
                fr = new
            frontier = np.array(fr, dtype=np.int64)
            continue
        starts = offsets[frontier]
        counts = offsets[frontier + 1] - starts
        ends = np.cumsum(counts)
        total = int(ends[-1])
        if total == 0:
            break
        slots = np.repeat(starts - (ends - counts), counts) + np.arange(total, dtype=np.int64)
        cand = nbr[slots]
        cand = cand[dist[cand] < 0]
        # Deduplicate in O(len(cand)): exactly one write per distinct vertex survives.
        rank = np.arange(cand.size, dtype=np.int64)
        owner[cand] = rank
        cand = cand[owner[cand] == rank]
        level += 1
        dist[cand] = level
        frontier = cand
    return dist


def hop_distance(edges, vertex_count, seeds, max_hops=None):
    """Hop distance ``i`` of techniques §1: the minimum number of edges to the nearest seed.

    ``edges``: ``(M, 2)`` integer vertex indices (undirected). ``vertex_count``: number of
    vertices. ``seeds``: integer vertex indices or a bool mask of length ``vertex_count``.
    ``max_hops``: None (unbounded) or a number ``>= 0``.

    Returns int64 ``(vertex_count,)``: 0 at the seeds, -1 where unreachable or farther than
    ``max_hops``. Linear time O(V + E): CSR adjacency built with numpy, then a
    level-synchronous breadth-first search with vectorised frontier expansion.
    """
    func = "hop_distance"
    vertex_count = _validate.count(vertex_count, func, "vertex_count")
    if vertex_count > MAX_VERTEX_COUNT:
        _validate.fail(func, f"vertex_count must be <= {MAX_VERTEX_COUNT}, got {vertex_count}")
    e = _validate.edges(edges, vertex_count, func)
    s = _validate.seeds(seeds, vertex_count, func)
    limit = None
    if max_hops is not None:
        limit = math.floor(_validate.finite_scalar(max_hops, func, "max_hops", minimum=0.0))
    return _hop_distance(e, vertex_count, s, limit)


# ------------------------------------------------------------------------ other metrics

def _coordinate_scale(p):
    """A power-of-two scale for ``p`` when squared coordinates would overflow or underflow
    (|p| beyond 1e150 or below 1e-150), else 1.0 (exact, unchanged results)."""
    big = float(np.abs(p).max()) if p.size else 0.0
    if big == 0.0 or 1e-150 < big < 1e150:
        return 1.0
    return float(2.0 ** math.frexp(big)[1])


def _edge_lengths(p, edges):
    scale = _coordinate_scale(p)
    if scale != 1.0:
        with np.errstate(over="ignore"):
            return scale * _edge_lengths(p / scale, edges)     # callers check finiteness
    diff = p[edges[:, 0]] - p[edges[:, 1]]
    return np.sqrt(np.einsum("ij,ij->i", diff, diff))


def _edge_length_distance(p, edges, seeds, limit):
    """Dijkstra over edge lengths; ``limit`` None or a float. Returns float64, -1 = none."""
    vertex_count = p.shape[0]
    result = np.full(vertex_count, -1.0)
    if seeds.size == 0 or vertex_count == 0:
        return result
    result[seeds] = 0.0
    if edges.shape[0] == 0:
        return result
    offsets, nbr, edge_id = _csr(edges, vertex_count)
    off = offsets.tolist()
    nb = nbr.tolist()
    wt = _edge_lengths(p, edges)[edge_id].tolist()
    inf = math.inf
    bound = inf if limit is None else limit
    dist = [inf] * vertex_count
    heap = []
    for v in seeds.tolist():
        dist[v] = 0.0
        heap.append((0.0, v))
    heapq.heapify(heap)
    pop, push = heapq.heappop, heapq.heappush
    while heap:
        d, v = pop(heap)
        if d > dist[v]:
            continue
        for j in range(off[v], off[v + 1]):
            nd = d + wt[j]
            w = nb[j]
            if nd < dist[w] and nd <= bound:
                dist[w] = nd
                push(heap, (nd, w))
    out = np.array(dist, dtype=np.float64)
    out[np.isinf(out)] = -1.0
    return out


def edge_length_distance(co, edges, seeds, max_distance=None):
    """Geodesic distance along edges (sum of edge lengths of the shortest edge path) to the
    nearest seed: the "edge-length geodesic" metric offered by techniques §1.

    Dijkstra's algorithm (heapq), O((V + E) log V). Returns float64 ``(N,)``: 0 at the seeds,
    -1 where unreachable or farther than ``max_distance`` (None = unbounded, else ``>= 0``).
    """
    func = "edge_length_distance"
    arr = _validate.points(co, func)
    e = _validate.edges(edges, arr.shape[0], func)
    s = _validate.seeds(seeds, arr.shape[0], func)
    limit = None
    if max_distance is not None:
        limit = _validate.finite_scalar(max_distance, func, "max_distance", minimum=0.0)
    return _edge_length_distance(_validate.as_f64(arr), e, s, limit)


def _euclidean_distance(p, seeds):
    n = p.shape[0]
    out = np.full(n, -1.0)
    if seeds.size == 0 or n == 0:
        return out
    scale = _coordinate_scale(p)
    if scale != 1.0:
        out = _euclidean_distance(p / scale, seeds)
        with np.errstate(over="ignore"):
            out *= scale
        return _validate.finite_result(out, "euclidean_distance", what="distances")
    targets = p[seeds]
    rows = max(1, _PAIR_BLOCK // targets.shape[0])
    for start in range(0, n, rows):
        chunk = p[start:start + rows]
        best = np.full(chunk.shape[0], np.inf)
        cols = max(1, _PAIR_BLOCK // chunk.shape[0])
        for s0 in range(0, targets.shape[0], cols):
            diff = chunk[:, None, :] - targets[None, s0:s0 + cols, :]
            np.minimum(best, np.einsum("ijk,ijk->ij", diff, diff).min(axis=1), out=best)
        out[start:start + chunk.shape[0]] = np.sqrt(best)
    return out


def euclidean_distance(co, seeds):
    """Straight-line distance from every vertex to the nearest seed (the "Euclidean" metric
    offered by techniques §1): ``min_s |p - p_s|``.

    Brute force in bounded-memory blocks (O(N * seeds) time). Returns float64 ``(N,)``;
    all -1 when there is no seed.
    """
    func = "euclidean_distance"
    arr = _validate.points(co, func)
    s = _validate.seeds(seeds, arr.shape[0], func)
    return _euclidean_distance(_validate.as_f64(arr), s)


def _mean_edge_length(p, edges, func):
    if edges.shape[0] == 0:
        _validate.fail(func, "mean edge length is undefined without edges")
    with np.errstate(over="ignore", invalid="ignore"):
        mean = float(_edge_lengths(p, edges).mean())
    if not math.isfinite(mean):
        _validate.fail(func, "mean edge length overflows (coordinates too large)")
    if not mean > 0.0:
        _validate.fail(func, "mean edge length is zero (all edges have zero length)")
    return mean


def mean_edge_length(co, edges):
    """Mean Euclidean length of the edges, ``sum |p_a - p_b| / M`` (the unit that turns
    GEODESIC and EUCLIDEAN distances into "about n edges", techniques §1).

    Raises ValueError when there are no edges or all have zero length.
    """
    func = "mean_edge_length"
    arr = _validate.points(co, func)
    e = _validate.edges(edges, arr.shape[0], func)
    return _mean_edge_length(_validate.as_f64(arr), e, func)


# ------------------------------------------------------------------------ distance, pull

def _distance(p, edges, seeds, metric, max_steps, func):
    if metric == "HOPS":
        limit = None if max_steps is None else math.floor(max_steps)
        return _hop_distance(edges, p.shape[0], seeds, limit).astype(np.float64)
    unit = _mean_edge_length(p, edges, func)
    if metric == "GEODESIC":
        limit = None if max_steps is None else max_steps * unit
        raw = _edge_length_distance(p, edges, seeds, limit)
    else:
        raw = _euclidean_distance(p, seeds)
    out = np.where(raw >= 0.0, raw / unit, -1.0)
    if max_steps is not None:
        out[out > max_steps] = -1.0
    return out


def distance(co, edges, seeds, metric="HOPS", max_steps=None):
    """The falloff's ``i`` of techniques §1 for every vertex, float64 ``(N,)``.

    ``metric``: ``"HOPS"`` (required default): hop count, see :func:`hop_distance`;
    ``"GEODESIC"``: :func:`edge_length_distance` / :func:`mean_edge_length`;
    ``"EUCLIDEAN"``: :func:`euclidean_distance` / :func:`mean_edge_length` (so that ``n``
    keeps meaning "about n edges"). The two scaled metrics need at least one edge of non-zero
    length. ``-1`` marks vertices unreachable or beyond ``max_steps`` (None or ``>= 0``).
    """
    func = "distance"
    arr = _validate.points(co, func)
    e = _validate.edges(edges, arr.shape[0], func)
    s = _validate.seeds(seeds, arr.shape[0], func)
    metric = _validate.choice(metric, METRICS, func, "metric")
    if max_steps is not None:
        max_steps = _validate.finite_scalar(max_steps, func, "max_steps", minimum=0.0)
    return _distance(_validate.as_f64(arr), e, s, metric, max_steps, func)


def pull(co, edges, seeds, displacement, n, k, metric="HOPS"):
    """Warp (techniques §1): ``co' = co + S(i)[:, None] * D``.

    ``i`` is :func:`distance` with ``metric``, ``S`` the :func:`falloff` with reach ``n`` and
    shape ``k``, ``D = displacement`` (a 3-vector, or ``(N, 3)`` per-vertex vectors). The seeds
    move by exactly ``D``; vertices farther than ``n`` or unreachable do not move.
    Returns a new array with the dtype of ``co``.
    """
    func = "pull"
    arr = _validate.points(co, func)
    e = _validate.edges(edges, arr.shape[0], func)
    s = _validate.seeds(seeds, arr.shape[0], func)
    d = _validate.vector(displacement, func, "displacement", rows=arr.shape[0])
    n = _validate.finite_scalar(n, func, "n", minimum=0.0)
    k = _validate.finite_scalar(k, func, "k")
    metric = _validate.choice(metric, METRICS, func, "metric")
    weights = _falloff(_distance(_validate.as_f64(arr), e, s, metric, n, func), n, k)
    return _displace(arr, weights, d, np.flatnonzero(weights), func)


def _displace(arr, weights, d, moving, func):
    """``arr + weights[:, None] * d`` computed on the rows ``moving`` only (the others have
    weight 0 and are copied): in float64, cast back to ``arr``'s dtype, so a float32 result
    is the float64 sum rounded once, the same as computing every row in float64."""
    out = arr.copy()
    if moving.size:
        _pull_rows(out, moving, arr[moving].astype(np.float64), weights[moving], d, func)
    return out


def _pull_rows(out, moving, rows, weights, d, func):
    """``out[moving] = rows + weights[:, None] * d`` (``d`` a 3-vector or per-vertex
    vectors of every row) with ``rows`` the moving rows in float64: summed in float64,
    checked finite and rounded once to ``out``'s dtype (what :func:`displace` and
    :meth:`Pull.deform` write)."""
    step = d if d.ndim == 1 else d[moving]
    out[moving] = _validate.finite_result(rows + weights[:, None] * step, func, out.dtype)


def displace(co, weights, displacement, moving=None):
    """The pull itself (techniques §1): ``co' = co + weights[:, None] * D``.

    ``weights`` ``(N,)`` are the per-vertex factors ``S(i)`` (e.g. :func:`pull_weights` of a
    cached :func:`distance`), ``D = displacement`` a 3-vector or ``(N, 3)`` per-vertex
    vectors. ``moving``: optionally the indices of the vertices whose weight is not 0 (e.g.
    ``np.flatnonzero(weights)``, cached with the weights); only those rows are computed, the
    others are copied. Returns a new array with the dtype of ``co`` (float32 stays float32:
    the moving rows are summed in float64 and rounded once).
    """
    func = "displace"
    arr, w, idx = _pull_inputs(co, weights, moving, func)
    d = _validate.vector(displacement, func, "displacement", rows=arr.shape[0])
    return _displace(arr, w, d, idx, func)


def _pull_inputs(co, weights, moving, func):
    """The validated ``(points, weights, moving indices)`` of :func:`displace` and
    :class:`Pull`."""
    arr = _validate.points(co, func)
    n = arr.shape[0]
    w = _validate.finite_array(weights, func, "weights", ndim=1)
    if w.shape[0] != n:
        _validate.fail(func, f"weights must have one value per vertex ({n}), got {w.shape[0]}")
    if moving is None:
        idx = np.flatnonzero(w)
    else:
        idx = _validate.as_array(moving, func, "moving")
        if idx.ndim != 1 or (idx.size and idx.dtype.kind not in "iu"):
            _validate.fail(func, "moving must be a 1-D array of vertex indices")
        if idx.size and (int(idx.min()) < 0 or int(idx.max()) >= n):
            _validate.fail(func, f"moving has vertex indices outside 0..{n - 1}")
        if np.count_nonzero(w) > idx.size:
            _validate.fail(func, "moving leaves out vertices whose weight is not 0")
    return arr, w, idx.astype(np.intp, copy=False)


def pull_bytes(n_vertices, n_moving, dtype=np.float32):
    """Bytes a :class:`Pull` of ``n_vertices`` points of ``dtype`` with ``n_moving`` moving
    vertices keeps (techniques §1): its copy of the points, and per moving vertex its index,
    its weight and its row in float64. Raises ValueError for a negative count or a moving
    count above the vertex count."""
    func = "pull_bytes"
    n = _validate.count(n_vertices, func, "n_vertices")
    m = _validate.count(n_moving, func, "n_moving")
    if m > n:
        _validate.fail(func, f"n_moving ({m}) is more than n_vertices ({n})")
    return int(n * 3 * np.dtype(dtype).itemsize + m * (np.dtype(np.intp).itemsize + 8 + 24))


class Pull:
    """Vertices and their pull weights bound once, for pulls of many displacements
    (techniques §1): ``Pull(co, weights, moving=None)`` validates its arguments as
    :func:`displace` does (the same ValueError for bad input) and keeps read-only copies of
    the points, of the moving vertices' indices and weights and of their rows in float64;
    then ``deform(displacement)`` is ``displace(co, weights, displacement, moving)``, the
    same new array bit for bit, with only the displacement validated (for a deformer
    animated through its displacement, with fixed seeds, reach and shape).
    Attributes: ``n_points``, ``moving`` (the indices, read-only), ``dtype`` (of the
    results: the points') and ``nbytes`` (bytes held, :func:`pull_bytes`)."""

    def __init__(self, co, weights, moving=None):
        arr, w, idx = _pull_inputs(co, weights, moving, "Pull")
        self._co = _validate.frozen(np.array(arr, copy=True))
        self._moving = _validate.frozen(np.array(idx, copy=True))
        self._weights = _validate.frozen(np.ascontiguousarray(w[idx], dtype=np.float64))
        self._rows = _validate.frozen(arr[idx].astype(np.float64))

    n_points = property(lambda self: self._co.shape[0], doc="Number of bound vertices.")
    moving = property(lambda self: self._moving, doc="Indices of the vertices that move.")
    dtype = property(lambda self: self._co.dtype, doc="dtype of the results.")

    @property
    def nbytes(self):
        return int(self._co.nbytes + self._moving.nbytes + self._weights.nbytes
                   + self._rows.nbytes)

    def deform(self, displacement):
        """``co + weights[:, None] * displacement`` (techniques §1), a new array of the
        points' dtype: the moving rows summed in float64 and rounded once, the others
        copied. ``displacement``: a 3-vector or ``(N, 3)`` per-vertex vectors."""
        func = "Pull.deform"
        d = _validate.vector(displacement, func, "displacement", rows=self._co.shape[0])
        out = self._co.copy()
        if self._moving.size:
            _pull_rows(out, self._moving, self._rows, self._weights, d, func)
        return out
