"""_cache.BoundedCache: at most its bound, the oldest entry first out, keys by value."""

from __future__ import annotations

import numpy as np
import pytest

from stagedecouple._cache import BoundedCache


def test_the_oldest_entry_goes_first_and_a_hit_does_not_renew_it() -> None:
    c: BoundedCache[bytes, int] = BoundedCache(3)
    for k in range(3):
        c.put(np.arange(k, k + 2).tobytes(), k)
    assert c.get(np.arange(0, 2).tobytes()) == 0  # keyed by value: a new, equal key
    c.put(b"new", 9)
    assert len(c) == 3
    assert c.get(np.arange(0, 2).tobytes()) is None  # the first put, though just read
    assert [c.get(np.arange(k, k + 2).tobytes()) for k in (1, 2)] == [1, 2]


def test_replacing_a_key_keeps_the_others() -> None:
    c: BoundedCache[str, int] = BoundedCache(2)
    c.put("a", 1), c.put("b", 2), c.put("a", 3)
    assert (c.get("a"), c.get("b"), len(c)) == (3, 2, 2)


def test_an_unhashable_key_is_a_type_error_and_a_bound_below_one_is_refused() -> None:
    c: BoundedCache[object, int] = BoundedCache(1)
    with pytest.raises(TypeError):
        c.get([1, 2])
    with pytest.raises(ValueError, match="at least one"):
        BoundedCache(0)


def test_closed_loops_keeps_the_parts_of_its_last_eight_design_sets() -> None:
    from stagedecouple.drive.drives import Hybrid
    from stagedecouple.loop import batch
    from stagedecouple.model.parameters import StageParameters

    batch._PARTS.clear()
    sets = [batch.designs_from([StageParameters()], [Hybrid()], pole_hz=10.0 + k)
            for k in range(10)]
    first = batch.closed_loops(sets[0])
    for designs in sets[1:]:
        batch.closed_loops(designs)
    assert len(batch._PARTS) == 8
    again = batch.closed_loops(sets[0])  # its parts went first: built again, the same
    np.testing.assert_array_equal(first.A, again.A)
    np.testing.assert_array_equal(first.B, again.B)
