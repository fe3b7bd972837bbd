"""ITM on designed 2-D stimuli whose outcome follows from the three steps by hand."""

from __future__ import annotations

import numpy as np
import pytest

from icac.agent.itm import ITM


def _feed(itm: ITM, points: list[tuple[float, float]]) -> list[int]:
    return [itm.update(np.array(p)) for p in points]


def test_first_two_stimuli_make_two_connected_nodes() -> None:
    itm = ITM(e_max=100.0)  # huge threshold: no later growth, but the first two always count
    assert _feed(itm, [(0, 0), (0.1, 0)]) == [0, 1]
    np.testing.assert_array_equal(itm.nodes, [[0, 0], [0.1, 0]])
    assert itm.edges == {(0, 1)}
    np.testing.assert_array_equal(itm.ids, [0, 1])


def test_far_stimuli_grow_the_map_near_ones_do_not() -> None:
    itm = ITM(e_max=1.0)
    _feed(itm, [(0, 0), (10, 0)])
    # (20, 0): n = (10, 0), n' = (0, 0); (w_n − x)·(w_n' − x) = (−10)(−20) > 0 and 10 > e_max.
    assert itm.update(np.array([20.0, 0.0])) == 1
    np.testing.assert_array_equal(itm.nodes[2], [20, 0])
    assert itm.edges == {(0, 1), (1, 2)}
    # (10, 0.5): outside the Thales sphere of n = (10, 0), n' = (0, 0) but only 0.5 from n.
    assert itm.update(np.array([10.0, 0.5])) == 1
    # (5, 0): 5 from both (0, 0) and (10, 0), but inside their Thales sphere: (−5)(5) < 0.
    assert itm.update(np.array([5.0, 0.0])) == 0
    assert len(itm) == 3 and itm.edges == {(0, 1), (1, 2)}


def _square_map() -> ITM:
    """A = (0, 0), B = (10, 0), C = (0, −3), D = (3, 0) with edges AB, AC, AD.

    C: n = A, n' = B, (0, 3)·(10, 3) = 9 > 0 and 3 > 1. D: n = A, n' = C (√18 < 7),
    (−3, 0)·(−3, −3) = 9 > 0 and 3 > 1.
    """
    itm = ITM(e_max=1.0)
    _feed(itm, [(0, 0), (10, 0), (0, -3), (3, 0)])
    assert itm.edges == {(0, 1), (0, 2), (0, 3)}
    return itm


def test_thales_test_removes_an_edge() -> None:
    itm = _square_map()
    # (20, 0): n = B, n' = D. Edge BD is added; for m = A: (w_B − w_D)·(w_A − w_D) = (7)(−3) < 0,
    # so D lies in the Thales sphere through B and A and edge AB goes. B keeps BD, so no node is
    # deleted; (20, 0) is outside the sphere of B, D and 10 from B: node 4 with edge B–4.
    assert itm.update(np.array([20.0, 0.0])) == 1
    assert itm.edges == {(0, 2), (0, 3), (1, 3), (1, 4)}
    assert len(itm) == 5


def test_orphan_node_is_deleted_and_ids_stay_stable() -> None:
    itm = _square_map()
    # (0.5, 1): n = A, n' = D. For m = B: (w_A − w_D)·(w_B − w_D) = (−3)(7) < 0 → AB removed and
    # B, now without edges, is deleted. For m = C: (−3, 0)·(−3, −3) = 9 > 0 → AC stays.
    # Node adaptation: (−0.5, −1)·(2.5, −1) = −0.25 < 0 → no new node.
    assert itm.update(np.array([0.5, 1.0])) == 0
    np.testing.assert_array_equal(itm.nodes, [[0, 0], [0, -3], [3, 0]])
    np.testing.assert_array_equal(itm.ids, [0, 2, 3])
    np.testing.assert_array_equal(itm.removed_ids, [1])
    assert itm.edges == {(0, 1), (0, 2)}
    # A new node gets a fresh id, never the deleted one's.
    assert itm.update(np.array([-5.0, 0.0])) == 0
    np.testing.assert_array_equal(itm.ids, [0, 2, 3, 4])
    assert itm.removed_ids.size == 0  # the last update's removals only
    assert itm.nearest(np.array([3.2, 0.1])) == 2  # rows shifted, the id of (3, 0) is still 3


def test_adapt_rate_moves_the_winner() -> None:
    itm = ITM(e_max=1.5, adapt_rate=0.5)
    _feed(itm, [(0, 0), (10, 0)])
    # n = (0, 0) moves halfway to (0, 2); then ‖x − w_n‖ = 1 < 1.5: no node.
    assert itm.update(np.array([0.0, 2.0])) == 0
    np.testing.assert_allclose(itm.nodes, [[0, 1], [10, 0]])
    plain = ITM(e_max=1.5)
    _feed(plain, [(0, 0), (10, 0), (0, 2)])
    np.testing.assert_array_equal(plain.nodes[0], [0, 0])
    assert len(plain) == 3  # without adaptation x is 2 > 1.5 from n: a node is added


def test_remove_close_second() -> None:
    points = [(0, 0), (1, 0), (-5, 0)]  # third: n = (0, 0), n' = (1, 0), 5 > e_max → new node
    plain = ITM(e_max=4.0)
    _feed(plain, points)
    assert len(plain) == 3
    itm = ITM(e_max=4.0, remove_close_second=True)
    assert _feed(itm, points) == [0, 1, 0]
    # ‖w_n − w_n'‖ = 1 < e_max / 2 = 2: n' = (1, 0) is removed with its edge.
    np.testing.assert_array_equal(itm.nodes, [[0, 0], [-5, 0]])
    np.testing.assert_array_equal(itm.ids, [0, 2])
    np.testing.assert_array_equal(itm.removed_ids, [1])
    assert itm.edges == {(0, 1)}


def test_neighbour_sets_stay_symmetric_and_removals_are_reported_over_a_long_stream() -> None:
    itm = ITM(e_max=0.5, adapt_rate=0.5, remove_close_second=True)  # winners move: some merge
    removed = []
    for x in np.random.default_rng(0).normal(scale=3.0, size=(1000, 2)):
        before = set(itm.ids.tolist())
        itm.update(x)
        assert set(itm.removed_ids.tolist()) == before - set(itm.ids.tolist())
        removed += itm.removed_ids.tolist()
    assert removed  # the stream did remove nodes
    assert all(0 <= i < j < len(itm) for i, j in itm.edges)
    for i in range(len(itm)):
        assert itm.neighbours(i) == {b if a == i else a for a, b in itm.edges if i in (a, b)}


def test_state_round_trip_and_validation() -> None:
    itm = _square_map()
    itm.update(np.array([0.5, 1.0]))
    copy = ITM(e_max=99.0)
    copy.load_state_dict(itm.state_dict())
    assert copy.e_max == 1.0
    rng = np.random.default_rng(0)
    for x in rng.normal(scale=6.0, size=(30, 2)):
        assert copy.update(x) == itm.update(x)
    np.testing.assert_array_equal(copy.nodes, itm.nodes)
    np.testing.assert_array_equal(copy.ids, itm.ids)
    assert copy.edges == itm.edges
    with pytest.raises(ValueError, match="vector of size 2"):
        itm.update(np.zeros(3))
    with pytest.raises(ValueError, match="finite"):
        itm.update(np.array([np.nan, 0.0]))
