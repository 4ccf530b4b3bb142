import numpy as np
import pytest

import momentmatch as mm
from momentmatch.optim import SearchBox, check_budget, latin_hypercube


def test_unit_box_round_trip_with_log_coordinates():
    box = SearchBox([0.1, 1e-6], [1.0, 1e-1], log_scale=[False, True])
    corners = np.array([[-1.0, -1.0], [1.0, 1.0], [0.0, 0.0]])
    x = box.from_unit(corners)
    np.testing.assert_allclose(x, [[0.1, 1e-6], [1.0, 1e-1], [0.55, 10**-3.5]])
    np.testing.assert_allclose(box.to_unit(x), corners, atol=1e-12)


def test_latin_hypercube_has_one_point_per_stratum():
    design = latin_hypercube(3, 8, np.random.default_rng(0))
    assert design.shape == (8, 3) and np.all(np.abs(design) <= 1)
    for column in design.T:
        assert sorted(np.floor((column + 1) / 2 * 8).astype(int)) == list(range(8))


def test_check_budget():
    assert check_budget(10, 4) == (10, 4)
    with pytest.raises(mm.ValidationError, match="n_initial: expected fewer than budget=4, got 4"):
        check_budget(4, 4)
    with pytest.raises(mm.ValidationError, match="budget: expected an integer >= 2"):
        check_budget(1, 1)
