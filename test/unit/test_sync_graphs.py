"""tps_sync.graphs against the thesis's worked examples (3.2.3, Examples 3.4.1-3.4.2)."""
import numpy as np
import pytest

from tps_sync import Graph, SwitchingSchedule
from tps_sync.graphs import Digraph, dwell_time

# Fig 3.14a, edges numbered by kappa-bar: (1,2)=1, (2,3)=2, (1,3)=3, (1,4)=4, (1,5)=5, (4,5)=6
FIG_3_14A = [(0, 1), (1, 2), (0, 2), (0, 3), (0, 4), (3, 4)]
B1 = np.array([[1, 0, 1, 1, 1, 0], [-1, 1, 0, 0, 0, 0], [0, -1, -1, 0, 0, 0],
               [0, 0, 0, -1, 0, 1], [0, 0, 0, 0, -1, -1]], float)   # (3.4.18) as printed


def test_incidence_matrix_and_null_space_of_example_3_4_1():
    g = Graph(5, FIG_3_14A)
    assert np.array_equal(g.incidence, B1)
    for v in ((1, 1, -1, 0, 0, 0), (0, 0, 0, 1, -1, 1)):          # N(B1) of (3.4.18)
        assert np.allclose(B1 @ np.array(v, float), 0.0)
    assert g.cycle_rank() == 2 == B1.shape[1] - np.linalg.matrix_rank(B1)
    assert g.is_connected() and not g.is_tree() and g.has_only_independent_cycles()
    assert sorted(sorted(c) for c in g.cycles()) == [[0, 1, 2], [3, 4, 5]]
    assert g.edge_index(2, 1) == g.edge_index(1, 2) == 1 and g.neighbors(0) == (1, 2, 3, 4)


def test_example_3_4_2_has_cycles_that_share_an_edge_and_trees_have_full_rank_BtB():
    g = Graph(6, FIG_3_14A + [(0, 5), (2, 5)])
    assert g.cycle_rank() == 3 and not g.has_only_independent_cycles()
    tree = Graph(5, [(0, 1), (1, 2), (0, 3), (3, 4)])
    assert tree.is_tree()
    assert np.min(np.linalg.eigvalsh(tree.incidence.T @ tree.incidence)) > 0   # Proposition 3.2.1
    assert not Graph(4, [(0, 1), (2, 3)]).is_connected()


def test_bad_graphs_are_named():
    for edges, match in (([(0, 0)], "self-loop"), ([(0, 5)], "agents are 0..3"),
                         ([(0, 1), (1, 0)], "twice"), ([(0,)], "pair")):
        with pytest.raises(ValueError, match=match):
            Graph(4, edges)
    with pytest.raises(ValueError, match="not in the graph"):
        Graph(3, [(0, 1)]).without((1, 2))
    with pytest.raises(ValueError, match="itself"):
        Digraph(2, [(0,), (0,)])


def test_dwell_time_and_chatter_bound():
    """Switches at 0, 0.1, 1, 2, 3: with chatter bound 1 the two close ones need tau_D <= 0.1;
    with chatter bound 2 the pair is absorbed: three switches in (0-, 1+) need tau_D <= 1."""
    r1 = dwell_time([0.0, 0.1, 1.0, 2.0, 3.0], chatter=1)
    assert r1.tau_d == pytest.approx(0.1) and r1.min_gap == pytest.approx(0.1)
    r2 = dwell_time([0.0, 0.1, 1.0, 2.0, 3.0], chatter=2)
    assert r2.tau_d == pytest.approx(1.0)
    s = SwitchingSchedule(2, [[(0.0, (1,)), (1.0, ())], [(0.0, (0,))]])
    assert s.neighbors(0, 0.99) == (1,) and s.neighbors(0, 1.0) == ()
    assert s.connected_until(1.5)            # agent 1 still measures 0: weakly connected
    assert not SwitchingSchedule(2, [[(0.0, (1,)), (1.0, ())], [(0.0, ())]]).connected_until(1.5)
    with pytest.raises(ValueError, match="start at t <= 0"):
        SwitchingSchedule(1, [[(1.0, ())]])
