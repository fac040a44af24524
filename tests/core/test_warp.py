# SPDX-License-Identifier: GPL-3.0-or-later
"""Tests of morph_addon.warp: falloff, distances and pull (techniques §1)."""

import collections
import math
import unittest
from unittest import mock

import numpy as np

from morph_addon import warp

# Hand-drawn test graph (10 vertices):
#
#     0 - 1 - 2 - 3        7 (isolated)      8 - 9
#         |       |
#         4 - 5   6
#
GRAPH_EDGES = np.array([(0, 1), (1, 2), (2, 3), (1, 4), (4, 5), (3, 6), (8, 9)])
GRAPH_V = 10


def _reference_bfs(edges, vertex_count, seeds, max_hops=None):
    adjacency = collections.defaultdict(list)
    for a, b in np.asarray(edges).tolist():
        adjacency[a].append(b)
        adjacency[b].append(a)
    dist = [-1] * vertex_count
    queue = collections.deque()
    for s in seeds:
        dist[s] = 0
        queue.append(s)
    while queue:
        v = queue.popleft()
        if max_hops is not None and dist[v] >= max_hops:
            continue
        for w in adjacency[v]:
            if dist[w] < 0:
                dist[w] = dist[v] + 1
                queue.append(w)
    return np.array(dist)


def _path(n, spacing=1.0):
    co = np.column_stack((np.arange(n) * spacing, np.zeros(n), np.zeros(n)))
    edges = np.column_stack((np.arange(n - 1), np.arange(1, n)))
    return co, edges


def _grid_edges(n):
    idx = np.arange(n * n).reshape(n, n)
    horizontal = np.column_stack((idx[:, :-1].ravel(), idx[:, 1:].ravel()))
    vertical = np.column_stack((idx[:-1].ravel(), idx[1:].ravel()))
    return np.concatenate((horizontal, vertical))


class TestFalloff(unittest.TestCase):
    def test_hand_values(self):
        np.testing.assert_array_equal(warp.falloff([0, 1, 2, 3, 4], 3, 0), [1.0, 0.75, 0.5, 0.25, 0.0])
        self.assertEqual(float(warp.falloff(1, n=3, k=0)), 0.75)
        self.assertEqual(float(warp.falloff(2, 3, 1)), 0.75)  # 1 - (2/4)^2
        self.assertEqual(float(warp.falloff(1, 3, -2)), 0.421875)  # (1 - 1/4)^3
        self.assertEqual(float(warp.falloff(2, 3, -2)), 0.125)  # (1/2)^3
        self.assertEqual(float(warp.falloff(3, 3, -2)), 0.015625)  # (1/4)^3
        self.assertEqual(float(warp.falloff(1, 1, 2)), 0.875)  # 1 - (1/2)^3
        self.assertEqual(float(warp.falloff(1, 1, -1)), 0.25)  # (1/2)^2
        self.assertEqual(float(warp.falloff(1.5, 2, 0)), 0.5)  # real distances
        self.assertEqual(float(warp.falloff(1, 3.0, 0.5)), 1 - 0.25 ** 1.5)  # real k

    def test_zero_outside_reach(self):
        np.testing.assert_array_equal(warp.falloff([-1, -0.5, 3.5, 4, 100], 3, 0), [0.0] * 5)
        np.testing.assert_array_equal(warp.falloff([0, 1], 0, 0), [1.0, 0.0])

    def test_s0_is_one_and_monotone(self):
        i = np.linspace(0.0, 6.0, 61)
        for k in (-4, -1, 0, 1, 4, 0.5, -0.5):
            with self.subTest(k=k):
                s = warp.falloff(i, 6, k)
                self.assertEqual(s[0], 1.0)
                self.assertTrue(np.all(np.diff(s) <= 0.0))
                self.assertTrue(np.all((s >= 0.0) & (s <= 1.0)))

    def test_rigid_linear_elastic_ordering(self):
        i = np.arange(1, 6)
        rigid, linear, elastic = (warp.falloff(i, 5, k) for k in (2, 0, -2))
        self.assertTrue(np.all(rigid > linear))
        self.assertTrue(np.all(linear > elastic))

    def test_shape_and_dtype(self):
        out = warp.falloff(np.array([[0, 1], [2, 3]], dtype=np.int32), 3, 0)
        self.assertEqual((out.shape, out.dtype), ((2, 2), np.float64))
        self.assertEqual(warp.falloff(np.zeros(0), 3, 0).shape, (0,))
        i = np.array([0.0, 1.0])
        warp.falloff(i, 3, 0)
        np.testing.assert_array_equal(i, [0.0, 1.0])

    def test_bad_input(self):
        for args in ((1, -1, 0), (1, np.nan, 0), (1, np.inf, 0), (1, 3, np.nan), (1, 3, np.inf),
                     ([np.nan], 3, 0), (["a"], 3, 0), (1, "3", 0), (1, True, 0), (1, None, 0),
                     (1, 3, [1, 2])):
            with self.subTest(args=args):
                with self.assertRaisesRegex(ValueError, r"^falloff: "):
                    warp.falloff(*args)

    def test_pull_weights(self):
        np.testing.assert_array_equal(warp.pull_weights([0, 1, 2, -1, 5], 3, 0), [1, 0.75, 0.5, 0, 0])
        with self.assertRaisesRegex(ValueError, r"^pull_weights: n"):
            warp.pull_weights([0], -2, 0)


class TestHopDistance(unittest.TestCase):
    def test_hand_graph(self):
        np.testing.assert_array_equal(warp.hop_distance(GRAPH_EDGES, GRAPH_V, [0]),
                                      [0, 1, 2, 3, 2, 3, 4, -1, -1, -1])
        np.testing.assert_array_equal(warp.hop_distance(GRAPH_EDGES, GRAPH_V, [0, 6]),
                                      [0, 1, 2, 1, 2, 3, 0, -1, -1, -1])
        np.testing.assert_array_equal(warp.hop_distance(GRAPH_EDGES, GRAPH_V, [5, 9]),
                                      [3, 2, 3, 4, 1, 0, 5, -1, 1, 0])
        np.testing.assert_array_equal(warp.hop_distance(GRAPH_EDGES, GRAPH_V, [7]),
                                      [-1] * 7 + [0, -1, -1])

    def test_mask_seeds_and_dtype(self):
        mask = np.zeros(GRAPH_V, dtype=bool)
        mask[[0, 6]] = True
        out = warp.hop_distance(GRAPH_EDGES, GRAPH_V, mask)
        self.assertEqual(out.dtype, np.int64)
        np.testing.assert_array_equal(out, [0, 1, 2, 1, 2, 3, 0, -1, -1, -1])
        np.testing.assert_array_equal(warp.hop_distance(GRAPH_EDGES, GRAPH_V, np.int64(3)),
                                      [3, 2, 1, 0, 3, 4, 1, -1, -1, -1])

    def test_max_hops(self):
        np.testing.assert_array_equal(warp.hop_distance(GRAPH_EDGES, GRAPH_V, [0], max_hops=2),
                                      [0, 1, 2, -1, 2, -1, -1, -1, -1, -1])
        np.testing.assert_array_equal(warp.hop_distance(GRAPH_EDGES, GRAPH_V, [0], max_hops=0),
                                      [0] + [-1] * 9)
        np.testing.assert_array_equal(warp.hop_distance(GRAPH_EDGES, GRAPH_V, [0], max_hops=2.5),
                                      [0, 1, 2, -1, 2, -1, -1, -1, -1, -1])

    def test_cycle_duplicates_self_loops_reversed(self):
        edges = [(0, 1), (2, 1), (2, 3), (4, 3), (4, 5), (0, 5), (0, 1), (3, 3)]
        np.testing.assert_array_equal(warp.hop_distance(edges, 6, [0]), [0, 1, 2, 3, 2, 1])

    def test_no_seeds_no_edges_empty(self):
        np.testing.assert_array_equal(warp.hop_distance(GRAPH_EDGES, GRAPH_V, []), [-1] * 10)
        np.testing.assert_array_equal(warp.hop_distance(np.zeros((0, 2), int), 3, [1]), [-1, 0, -1])
        np.testing.assert_array_equal(warp.hop_distance([], 3, [1]), [-1, 0, -1])
        self.assertEqual(warp.hop_distance(np.zeros((0, 2), int), 0, []).shape, (0,))

    def test_inputs_not_mutated(self):
        edges = GRAPH_EDGES.copy()
        seeds = np.array([3, 0])
        warp.hop_distance(edges, GRAPH_V, seeds)
        np.testing.assert_array_equal(edges, GRAPH_EDGES)
        np.testing.assert_array_equal(seeds, [3, 0])

    def test_matches_reference_bfs_in_both_expansion_modes(self):
        rng = np.random.default_rng(42)
        vertex_count = 3000
        edges = rng.integers(0, vertex_count, size=(4500, 2))
        seeds = [0, 17, 2999]
        for small in (0, 48, 10**9):  # always vectorised / default hybrid / always Python
            for max_hops in (None, 3):
                with self.subTest(small=small, max_hops=max_hops), \
                        mock.patch.object(warp, "_SMALL_FRONTIER", small):
                    np.testing.assert_array_equal(
                        warp.hop_distance(edges, vertex_count, seeds, max_hops=max_hops),
                        _reference_bfs(edges, vertex_count, seeds, max_hops=max_hops))

    def test_million_vertex_path_and_grid(self):
        n = 1_000_000
        _, edges = _path(n)
        out = warp.hop_distance(edges, n, [0])
        self.assertEqual(out[-1], n - 1)
        np.testing.assert_array_equal(out[:5], [0, 1, 2, 3, 4])
        out = warp.hop_distance(edges, n, [n // 2], max_hops=10)
        self.assertEqual(int((out >= 0).sum()), 21)
        side = 1000
        out = warp.hop_distance(_grid_edges(side), side * side, [0])
        rows, cols = np.divmod(np.arange(side * side), side)
        np.testing.assert_array_equal(out, rows + cols)  # Manhattan distance from the corner

    def test_bad_input(self):
        cases = [
            (np.zeros((3, 3), int), 10, [0]),
            (np.zeros(4, int), 10, [0]),
            (np.array([[0.0, 1.0]]), 10, [0]),
            (np.array([[0, 10]]), 10, [0]),
            (np.array([[-1, 2]]), 10, [0]),
            (GRAPH_EDGES, -1, [0]),
            (GRAPH_EDGES, 10.0, [0]),
            (GRAPH_EDGES, True, [0]),
            (GRAPH_EDGES, 10, [10]),
            (GRAPH_EDGES, 10, [-1]),
            (GRAPH_EDGES, 10, [0.5]),
            (GRAPH_EDGES, 10, np.zeros(9, bool)),
            (GRAPH_EDGES, 10, [[0, 1]]),
            ("edges", 10, [0]),
        ]
        for edges, vertex_count, seeds in cases:
            with self.subTest(edges=edges, vertex_count=vertex_count, seeds=seeds):
                with self.assertRaisesRegex(ValueError, r"^hop_distance: "):
                    warp.hop_distance(edges, vertex_count, seeds)
        for max_hops in (-1, np.nan, np.inf, "2"):
            with self.assertRaisesRegex(ValueError, r"^hop_distance: max_hops"):
                warp.hop_distance(GRAPH_EDGES, GRAPH_V, [0], max_hops=max_hops)


# 0 (0,0,0) -3- 1 (3,0,0) -4- 2 (3,4,0) -sqrt(65)- 3 (10,0,0); shortcut 0-2 (5); 4 isolated
TRI_CO = np.array([[0.0, 0, 0], [3, 0, 0], [3, 4, 0], [10, 0, 0], [0, 0, 9]])
TRI_EDGES = np.array([(0, 1), (1, 2), (2, 3), (0, 2)])


class TestOtherMetrics(unittest.TestCase):
    def test_edge_length_distance_hand_values(self):
        out = warp.edge_length_distance(TRI_CO, TRI_EDGES, [0])
        np.testing.assert_allclose(out, [0.0, 3.0, 5.0, 5.0 + math.sqrt(65.0), -1.0], rtol=1e-15)
        out = warp.edge_length_distance(TRI_CO, TRI_EDGES, [0], max_distance=4.0)
        np.testing.assert_array_equal(out, [0.0, 3.0, -1.0, -1.0, -1.0])
        out = warp.edge_length_distance(TRI_CO, TRI_EDGES, [3, 4])
        np.testing.assert_allclose(out, [5.0 + math.sqrt(65.0), 4.0 + math.sqrt(65.0),
                                         math.sqrt(65.0), 0.0, 0.0])
        self.assertEqual(warp.edge_length_distance(TRI_CO, TRI_EDGES, []).tolist(), [-1.0] * 5)

    def test_edge_length_distance_path_equals_hops(self):
        co, edges = _path(50, spacing=1.0)
        np.testing.assert_allclose(warp.edge_length_distance(co, edges, [10]),
                                   np.abs(np.arange(50) - 10.0))

    def test_euclidean_distance_hand_values(self):
        co = np.array([[0.0, 0, 0], [3, 4, 0], [1, 0, 0], [0, 0, -2]])
        np.testing.assert_array_equal(warp.euclidean_distance(co, [0]), [0.0, 5.0, 1.0, 2.0])
        np.testing.assert_allclose(warp.euclidean_distance(co, [0, 1]), [0.0, 0.0, 1.0, 2.0])
        self.assertEqual(warp.euclidean_distance(co, []).tolist(), [-1.0] * 4)
        self.assertEqual(warp.euclidean_distance(np.zeros((0, 3)), []).shape, (0,))

    def test_euclidean_distance_chunked(self):
        rng = np.random.default_rng(3)
        co = rng.normal(size=(200, 3))
        seeds = rng.choice(200, size=30, replace=False)
        full = np.sqrt(((co[:, None, :] - co[None, seeds, :]) ** 2).sum(-1)).min(1)
        for block in (1, 7, 1 << 18):
            with self.subTest(block=block), mock.patch.object(warp, "_PAIR_BLOCK", block):
                np.testing.assert_allclose(warp.euclidean_distance(co, seeds), full, rtol=1e-14)

    def test_mean_edge_length(self):
        self.assertEqual(warp.mean_edge_length(TRI_CO, [(0, 1), (1, 2)]), 3.5)
        self.assertEqual(warp.mean_edge_length(TRI_CO, TRI_EDGES[[0, 1, 3]]), 4.0)
        with self.assertRaisesRegex(ValueError, r"^mean_edge_length: .*without edges"):
            warp.mean_edge_length(TRI_CO, np.zeros((0, 2), int))
        with self.assertRaisesRegex(ValueError, r"^mean_edge_length: .*zero"):
            warp.mean_edge_length(np.zeros((2, 3)), [(0, 1)])

    def test_distance_metrics(self):
        co, edges = TRI_CO[:3], TRI_EDGES[[0, 1, 3]]  # edge lengths 3, 4, 5: mean 4
        np.testing.assert_array_equal(warp.distance(co, edges, [0]), [0.0, 1.0, 1.0])
        self.assertEqual(warp.distance(co, edges, [0]).dtype, np.float64)
        np.testing.assert_allclose(warp.distance(co, edges, [0], "GEODESIC"), [0.0, 0.75, 1.25])
        np.testing.assert_allclose(warp.distance(co, edges, [1], "EUCLIDEAN"), [0.75, 0.0, 1.0])
        np.testing.assert_allclose(warp.distance(co, edges, [0], "GEODESIC", max_steps=1),
                                   [0.0, 0.75, -1.0])
        np.testing.assert_allclose(warp.distance(co, edges, [1], "EUCLIDEAN", max_steps=0.8),
                                   [0.75, 0.0, -1.0])
        np.testing.assert_array_equal(warp.distance(TRI_CO, TRI_EDGES, [0], max_steps=1),
                                      [0.0, 1.0, 1.0, -1.0, -1.0])

    def test_distance_bad_input(self):
        for metric in ("hops", "MANHATTAN", None, 0):
            with self.assertRaisesRegex(ValueError, r"^distance: metric"):
                warp.distance(TRI_CO, TRI_EDGES, [0], metric=metric)
        with self.assertRaisesRegex(ValueError, r"^distance: max_steps"):
            warp.distance(TRI_CO, TRI_EDGES, [0], max_steps=-1)
        with self.assertRaisesRegex(ValueError, r"^distance: mean edge length"):
            warp.distance(TRI_CO, np.zeros((0, 2), int), [0], metric="EUCLIDEAN")
        with self.assertRaisesRegex(ValueError, r"^edge_length_distance: max_distance"):
            warp.edge_length_distance(TRI_CO, TRI_EDGES, [0], max_distance=np.nan)
        with self.assertRaisesRegex(ValueError, r"^euclidean_distance: co"):
            warp.euclidean_distance(np.array([[np.nan, 0.0, 0.0]]), [0])
        with self.assertRaisesRegex(ValueError, r"^edge_length_distance: edges"):
            warp.edge_length_distance(TRI_CO, [(0, 5)], [0])


class TestPull(unittest.TestCase):
    def test_path_linear(self):
        co, edges = _path(6)
        out = warp.pull(co, edges, [0], [0.0, 0.0, 1.0], n=3, k=0)
        np.testing.assert_array_equal(out[:, 2], [1.0, 0.75, 0.5, 0.25, 0.0, 0.0])
        np.testing.assert_array_equal(out[:, :2], co[:, :2])
        out = warp.pull(co, edges, [0], [0.0, 0.0, 1.0], n=3, k=-2)
        np.testing.assert_array_equal(out[:, 2], [1.0, 0.421875, 0.125, 0.015625, 0.0, 0.0])

    def test_seeds_move_by_d_far_and_unreachable_vertices_fixed(self):
        rng = np.random.default_rng(5)
        co = rng.normal(size=(GRAPH_V, 3))
        d = np.array([0.3, -1.25, 2.0])
        out = warp.pull(co, GRAPH_EDGES, [0, 6], d, n=1, k=1)
        np.testing.assert_array_equal(out[[0, 6]], co[[0, 6]] + d)
        # hop distances from {0, 6}: [0, 1, 2, 1, 2, 3, 0, -1, -1, -1]; n = 1
        np.testing.assert_array_equal(out[[2, 4, 5, 7, 8, 9]], co[[2, 4, 5, 7, 8, 9]])
        np.testing.assert_allclose(out[[1, 3]], co[[1, 3]] + 0.75 * d)  # 1 - (1/2)^2

    def test_mask_seeds_and_per_vertex_displacement(self):
        co, edges = _path(4)
        mask = np.array([False, False, False, True])
        d = np.zeros((4, 3))
        d[:, 1] = [10.0, 20.0, 30.0, 40.0]
        out = warp.pull(co, edges, mask, d, n=1, k=0)
        np.testing.assert_array_equal(out[:, 1], [0.0, 0.0, 15.0, 40.0])

    def test_weights_reapplied_match_pull(self):
        co, edges = _path(8)
        dist = warp.distance(co, edges, [2], max_steps=4)
        w = warp.pull_weights(dist, 4, 1)
        for d in ([1.0, 0.0, 0.0], [0.0, -2.0, 0.5]):
            np.testing.assert_allclose(co + w[:, None] * np.array(d),
                                       warp.pull(co, edges, [2], d, 4, 1))

    def test_geodesic_on_unit_path_equals_hops(self):
        co, edges = _path(10, spacing=0.5)
        a = warp.pull(co, edges, [4], [0, 0, 1], 3, 0)
        b = warp.pull(co, edges, [4], [0, 0, 1], 3, 0, metric="GEODESIC")
        c = warp.pull(co, edges, [4], [0, 0, 1], 3, 0, metric="EUCLIDEAN")
        np.testing.assert_allclose(b, a, atol=1e-15)
        np.testing.assert_allclose(c, a, atol=1e-15)

    def test_dtype_and_no_mutation(self):
        co, edges = _path(5)
        co32 = co.astype(np.float32)
        before = co32.copy()
        out = warp.pull(co32, edges, [0], [0, 0, 1], 2, 0)
        self.assertEqual(out.dtype, np.float32)
        np.testing.assert_array_equal(co32, before)
        self.assertFalse(np.shares_memory(out, co32))
        np.testing.assert_allclose(out[:, 2], [1.0, 2 / 3, 1 / 3, 0.0, 0.0], rtol=1e-6)
        out = warp.pull(co.astype(int), edges, [0], [0, 0, 1], 2, 0)
        self.assertEqual(out.dtype, np.float64)
        self.assertEqual(warp.pull(np.zeros((0, 3)), [], [], [0, 0, 1], 2, 0).shape, (0, 3))

    def test_bad_input(self):
        co, edges = _path(5)
        for kwargs in ({"displacement": [0, 1]}, {"displacement": [0, np.nan, 1]},
                       {"displacement": np.zeros((4, 3))}, {"n": -1}, {"n": np.nan},
                       {"k": np.inf}, {"metric": "FAST"}, {"seeds": [7]},
                       {"co": np.zeros((5, 2))}, {"edges": [(0, 9)]}):
            args = {"co": co, "edges": edges, "seeds": [0], "displacement": [0, 0, 1],
                    "n": 2, "k": 0}
            args.update(kwargs)
            with self.subTest(kwargs=kwargs):
                with self.assertRaisesRegex(ValueError, r"^pull: "):
                    warp.pull(**args)



class TestBoundPull(unittest.TestCase):
    """``warp.Pull``: the points and weights bound once, then ``deform(D)`` gives
    ``displace(co, weights, D, moving)`` bit for bit, with the same errors for bad input."""

    def inputs(self, dtype, n=2000, seed=0):
        r = np.random.default_rng(seed)
        co = r.uniform(-2.0, 2.0, (n, 3)).astype(dtype)
        w = np.where(r.random(n) < 0.1, r.random(n), 0.0)
        return co, w

    def test_same_as_displace(self):
        for dtype in (np.float32, np.float64):
            co, w = self.inputs(dtype)
            moving = np.flatnonzero(w)
            per_vertex = np.random.default_rng(4).normal(size=co.shape)
            for mv in (None, moving):
                pull = warp.Pull(co, w, mv)
                self.assertEqual(pull.dtype, np.dtype(dtype))
                self.assertEqual(pull.n_points, len(co))
                np.testing.assert_array_equal(pull.moving, moving)
                for d in ((0.0, 0.0, 0.0), (0.3, -1.2, 2.5), per_vertex):
                    with self.subTest(dtype=dtype, moving=mv is not None, d=np.shape(d)):
                        got = pull.deform(d)
                        self.assertEqual(got.dtype, np.dtype(dtype))
                        np.testing.assert_array_equal(got, warp.displace(co, w, d, moving))
        # nothing moves: a copy
        co, _ = self.inputs(np.float32)
        got = warp.Pull(co, np.zeros(len(co))).deform((1.0, 2.0, 3.0))
        np.testing.assert_array_equal(got, co)
        self.assertFalse(np.shares_memory(got, co))

    def test_bound_once_inputs_kept(self):
        co, w = self.inputs(np.float32)
        before_co, before_w = co.copy(), w.copy()
        pull = warp.Pull(co, w)
        co[:] = 0.0                 # the caller's arrays change later: the binding holds
        w[:] = 1.0
        want = warp.displace(before_co, before_w, (0.0, 0.0, 1.0))
        np.testing.assert_array_equal(pull.deform((0.0, 0.0, 1.0)), want)
        self.assertGreater(pull.nbytes, before_co.nbytes)
        out = pull.deform((1.0, 0.0, 0.0))
        out[:] = 7.0                # results are new arrays
        np.testing.assert_array_equal(pull.deform((0.0, 0.0, 1.0)), want)

    def test_bytes(self):
        for dtype in (np.float32, np.float64):
            co, w = self.inputs(dtype)
            pull = warp.Pull(co, w)
            self.assertEqual(pull.nbytes, warp.pull_bytes(len(co), pull.moving.size, dtype))
        with self.assertRaisesRegex(ValueError, r"^pull_bytes: "):
            warp.pull_bytes(10, 11)
        with self.assertRaisesRegex(ValueError, r"^pull_bytes: "):
            warp.pull_bytes(-1, 0)

    def test_bad_input(self):
        co, w = self.inputs(np.float64, n=10)
        for args, pattern in (((co[:, :2], w), "shape"), ((co, w[:5]), "one value per vertex"),
                              ((co, np.full(10, np.nan)), "finite"),
                              ((co, w, [0, 20]), "outside"),
                              ((co, np.ones(10), [0, 1]), "leaves out")):
            with self.subTest(pattern=pattern):
                with self.assertRaisesRegex(ValueError, r"^Pull: .*" + pattern):
                    warp.Pull(*args)
        pull = warp.Pull(co, w)
        for d, pattern in (((1.0, math.nan, 0.0), "finite"), ((1.0, 2.0), "shape")):
            with self.assertRaisesRegex(ValueError, r"^Pull.deform: .*" + pattern):
                pull.deform(d)
        # an overflowing result is refused, not returned
        big = warp.Pull(np.full((3, 3), 3e38, np.float32), np.ones(3))
        with self.assertRaisesRegex(ValueError, r"^Pull.deform: "):
            big.deform((3e38, 0.0, 0.0))


if __name__ == "__main__":
    unittest.main()
