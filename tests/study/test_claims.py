"""The claims' tables: shares above a Fit, paired median differences with bootstrap intervals, costs."""

import numpy as np
import pytest

from momentmatch.study import claims
from momentmatch.study.records import TaskRecord


def _rows(fits_by_method, status="done", cpu=1.0):
    return [TaskRecord("s2", method, run, seed=run, status=status, fit=fit, cpu_seconds=cpu * (run + 1))
            for method, fits in fits_by_method.items() for run, fit in enumerate(fits)]


def test_the_share_above_counts_fits_strictly_above_the_threshold():
    rows = _rows({"m2": [0.95, 0.9, 0.89, 0.99]})
    assert claims.share_above(rows, "s2", "m2") == 0.5
    assert np.isnan(claims.share_above(rows, "s2", "m3"))


def test_a_constant_shift_is_its_own_difference_and_interval():
    rng = np.random.default_rng(1)
    m2 = rng.uniform(0.9, 1.0, 30)
    d = claims.median_difference(_rows({"m2": m2, "m3": m2 - 0.01}), "s2", "m3", "m2")
    assert d.runs == 30 and d.difference == pytest.approx(-0.01, abs=1e-12)
    assert d.low == d.high == d.difference


def test_the_difference_is_of_medians_over_runs_both_finished_with_a_repeatable_interval():
    rng = np.random.default_rng(2)
    m2, m3 = rng.uniform(0.9, 1.0, 40), rng.uniform(0.88, 1.0, 40)
    rows = _rows({"m2": m2, "m3": m3})
    rows.append(TaskRecord("s2", "m3", 40, seed=40, status="failed", error="boom"))
    rows.append(TaskRecord("s2", "m2", 41, seed=41, status="done", fit=0.1))  # m3 has no run 41
    d = claims.median_difference(rows, "s2", "m3", "m2")
    assert d.runs == 40 and d.difference == np.median(m3) - np.median(m2)
    assert d.low < d.difference < d.high
    assert claims.median_difference(rows, "s2", "m3", "m2") == d  # the bootstrap draws from a fixed seed
    # Resampling pairs: a far wider spread of a sample's median than of this interval is impossible.
    assert d.high - d.low < 0.05


def test_the_markdown_has_every_table_and_the_median_cpu_seconds():
    rows = _rows({"m1": [0.8, 0.95, 0.97], "m2": [0.96, 0.97, 0.98]})
    text = claims.claims_markdown(rows, ["s2"], ["m1", "m2"])
    assert "| s2 | 67% | 100% |" in text
    assert "| s2 | -0.0200 [" in text and "Fit above 0.9\n" in text
    assert "| s2 | 2.00 | 2.00 |" in text
    assert "| s2 | - | - |" in text  # no radii recorded


def test_the_floquet_radii_are_the_medians_of_those_recorded():
    rows = _rows({"m2": [0.9, 0.9, 0.9]})
    for row, (radius, designed) in zip(rows, [(2.5, 0.1), (2.4, 0.3), (2.6, None)]):
        row.floquet_radius, row.designed_floquet_radius = radius, designed
    assert claims.median_floquet_radii(rows, "s2") == (2.5, 0.2)
    assert "| s2 | 2.5 | 0.2 |" in claims.claims_markdown(rows, ["s2"], ["m2"])


def test_a_study_without_m2_has_no_table_of_differences_from_it():
    text = claims.claims_markdown(_rows({"m3": [0.9, 0.95, 0.97], "m4": [0.9, 0.9, 0.9]}), ["s2"], ["m3", "m4"])
    assert "Median Fit minus" not in text and "| s2 | 67% | 0% |" in text
