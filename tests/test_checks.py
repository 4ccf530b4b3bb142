import numpy as np
import pytest

import momentmatch as mm
from momentmatch._checks import (as_float_array, as_rng, call_checked, nonnegative_float, positive_float, positive_int,
                                 strictly_increasing)


def test_as_float_array_copies_and_checks():
    source = [[1, 2], [3, 4]]
    arr = as_float_array("x", source, 2)
    assert arr.dtype == float and arr.shape == (2, 2)
    with pytest.raises(mm.ValidationError, match=r"x: expected a 1-D array, got shape \(2, 2\)"):
        as_float_array("x", source, 1)
    with pytest.raises(mm.ValidationError, match="x: expected finite values, found 1 NaN or infinite entries"):
        as_float_array("x", [1.0, np.inf], 1)
    with pytest.raises(mm.ValidationError, match="x: expected an array of numbers, got dict"):
        as_float_array("x", {"a": 1}, 1)


def test_scalar_checks_name_the_field():
    assert positive_int("n", np.int64(3)) == 3
    for bad in (0, True, 2.0):
        with pytest.raises(mm.ValidationError, match="n: expected an integer >= 1"):
            positive_int("n", bad)
    assert nonnegative_float("v", 0) == 0.0
    assert positive_float("r", np.float32(0.5)) == 0.5 and positive_float("r", np.inf, allow_inf=True) == np.inf
    for bad in (0, -1.0, True, "1", np.nan, np.inf):
        with pytest.raises(mm.ValidationError, match="r: expected a positive finite number"):
            positive_float("r", bad)
    with pytest.raises(mm.ValidationError, match="v: expected a finite number >= 0, got nan"):
        nonnegative_float("v", float("nan"))
    with pytest.raises(mm.ValidationError, match=r"t: expected strictly increasing times, but t\[2\]=1.0"):
        strictly_increasing("t", np.array([0.0, 1.0, 1.0]))


def test_as_rng_accepts_a_generator_or_a_seed_only():
    gen = np.random.default_rng(1)
    assert as_rng("rng", gen) is gen
    assert as_rng("rng", 4).integers(1000) == np.random.default_rng(4).integers(1000)
    for bad in (None, -1, 1.5, True):
        with pytest.raises(mm.ValidationError, match="rng: expected a numpy.random.Generator or a non-negative"):
            as_rng("rng", bad)


def test_call_checked_reports_the_callback():
    assert call_checked("f", lambda x: 2 * x, (np.ones(2),), (2,)).tolist() == [2.0, 2.0]
    with pytest.raises(mm.ValidationError, match="f: calling it at the origin raised ZeroDivisionError"):
        call_checked("f", lambda x: 1 / 0, (np.ones(2),), (2,))
    with pytest.raises(mm.ValidationError, match=r"f: expected a result of shape \(3,\) at the origin, got shape \(2,\)"):
        call_checked("f", lambda x: x, (np.ones(2),), (3,))
