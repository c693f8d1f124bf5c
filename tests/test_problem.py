"""armtraj._solvers.problem: the segment maps of Layout.affine, shared between layouts."""

from __future__ import annotations

import numpy as np
import pytest

from armtraj._model.arm import get_arm
from armtraj._solvers import problem as P
from armtraj._solvers.problem import Layout, Problem

ARM = get_arm(None)
POS = np.radians([[20.0, 100.0], [40.0, 80.0], [60.0, 60.0], [80.0, 40.0]])
S = np.linspace(0.0, 1.0, 7)


def _layout(knots, pos=POS, start_state=None, K=6):
    s0 = np.zeros((2, 2)) if start_state is None else start_state
    return Layout(Problem(ARM, "horizontal", np.asarray(knots, float), pos, ARM.B, s0, np.zeros((2, 2))), K)


def test_a_segment_map_is_shared_exactly_where_it_cannot_differ():
    """Two layouts that differ in one knot time share the maps of the segments that knot does not
    touch (the same arrays, read-only), and recompute the others."""
    a, b = _layout([0.0, 0.3, 0.6, 1.0]), _layout([0.0, 0.3, 0.65, 1.0])
    for j in (0, 1, 2):
        fresh = a._affine(j, S, 3)
        np.testing.assert_array_equal(a.affine(j, S, 3)[1], fresh[1])
        np.testing.assert_array_equal(a.affine(j, S, 3)[0], fresh[0])
    assert b.affine(0, S, 3)[1] is a.affine(0, S, 3)[1]  # same duration, ends and states
    assert b.affine(1, S, 3)[1] is not a.affine(1, S, 3)[1]  # its duration changed
    assert not a.affine(0, S, 3)[1].flags.writeable
    with pytest.raises(ValueError):
        a.affine(0, S, 3)[0][0, 0] = 1.0


@pytest.mark.parametrize("change", ["start state", "position", "nodes", "order", "basis size"])
def test_anything_a_segment_map_depends_on_gives_another(change):
    a = _layout([0.0, 0.3, 0.6, 1.0])
    s, order, K, kw = S, 3, 6, {}
    if change == "start state":
        kw = dict(start_state=np.full((2, 2), 0.1))
    elif change == "position":
        kw = dict(pos=POS + np.array([[1e-3, 0.0], [0, 0], [0, 0], [0, 0]]))
    elif change == "nodes":
        s = np.linspace(0.0, 1.0, 8)
    elif change == "order":
        order = 4
    else:
        K = 7
    b = _layout([0.0, 0.3, 0.6, 1.0], K=K, **kw)
    c, X = b.affine(0, s, order)
    assert X is not a.affine(0, S, 3)[1]
    fresh = b._affine(0, s, order)
    np.testing.assert_array_equal(c, fresh[0])
    np.testing.assert_array_equal(X, fresh[1])


def test_the_maps_kept_stay_within_their_byte_budget(monkeypatch):
    monkeypatch.setattr(P, "_AFFINE", {})
    monkeypatch.setattr(P, "_AFFINE_BYTES", [0])
    monkeypatch.setattr(P, "_AFFINE_MAX_BYTES", 20_000)
    for k in range(20):
        _layout([0.0, 0.3 + 0.01 * k, 0.6, 1.0]).affine(0, S, 3)
    assert P._AFFINE_BYTES[0] <= 20_000
    assert P._AFFINE_BYTES[0] == sum(c.nbytes + X.nbytes for c, X in P._AFFINE.values())
    assert 1 <= len(P._AFFINE) < 20
