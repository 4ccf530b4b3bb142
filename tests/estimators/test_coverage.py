"""Extrapolation diagnostics: coverage in data spacings, and the ExtrapolationWarning."""

import warnings

import numpy as np
import pytest

import momentmatch as mm
from closed_forms import make_lti
from momentmatch.estimators.coverage import EXTRAPOLATION_DISTANCE, MAX_POINTS, data_region, distances


def test_the_data_orbit_is_covered_and_far_states_are_not(lti, lti_data):
    est = mm.PolynomialMoment(degree=1).fit(lti_data)
    assert np.all(est.coverage(lti_data.omega) == 0.0)
    # Halfway between neighbouring samples: half a spacing, or a little more where the window's
    # 1.1 passes interleave (the largest step of the distances mixes the gaps on both sides).
    midpoints = 0.5 * (lti_data.omega[1:] + lti_data.omega[:-1])
    assert np.all(est.coverage(midpoints) <= 1.0)
    assert np.median(est.coverage(midpoints)) <= 0.5 + 1e-6
    assert est.coverage([[50.0, 0.0]])[0] > 1000


def test_the_warning_gives_the_share_and_can_be_silenced(lti, lti_data):
    est = mm.PolynomialMoment(degree=1).fit(lti_data)
    inside = lti_data.omega[:80]
    outside = 40.0 * lti_data.omega[:20]
    with warnings.catch_warnings():
        warnings.simplefilter("error", mm.ExtrapolationWarning)
        est.predict(np.vstack((inside, outside[:8])))  # 8 of 88: not more than 10%
    with pytest.warns(mm.ExtrapolationWarning, match=r"PolynomialMoment.predict: 20% of the 100 states lie farther "
                                                     r"than 3 data spacings"):
        est.predict(np.vstack((inside, outside)))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        warnings.simplefilter("ignore", mm.ExtrapolationWarning)
        est.predict(outside)


def test_data_are_thinned_to_at_most_max_points_without_aliasing():
    """Symmetric data tie in the first column: every other sorted row would lie on one half of the circle."""
    t = np.linspace(0.0, 2.0 * np.pi, 2 * MAX_POINTS, endpoint=False)
    q = np.column_stack((np.cos(t), np.sin(t)))
    points, spacings = data_region(q)
    assert len(points) == MAX_POINTS and np.all(np.isin(points, q).all(axis=1))  # kept points are data points
    assert abs(int(np.sum(points[:, 1] > 0)) - MAX_POINTS // 2) < 0.05 * MAX_POINTS  # both halves
    assert np.all(distances(points, spacings, q) <= 3.0)  # every sample is covered


def test_any_order_of_the_rows_gives_the_same_coverage():
    """Thinned data too: the kept points are every k-th distinct point in sorted order."""
    rng = np.random.default_rng(0)
    t = np.sort(rng.uniform(0.0, 40.0, 3 * MAX_POINTS + 11))
    omega = np.column_stack((np.cos(t), -np.sin(t)))
    z = omega[:, 0] + 0.5 * omega[:, 0] ** 3
    queries = 1.2 * rng.standard_normal((500, 2))
    base = mm.PolynomialMoment(degree=3).fit(omega, z).coverage(queries)
    for rows in (rng.permutation(len(t)), np.arange(len(t))[::-1]):
        np.testing.assert_allclose(mm.PolynomialMoment(degree=3).fit(omega[rows], z[rows]).coverage(queries), base,
                                   rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("passes, offset", [(2, 1e-6), (12, 1e-7), (40, 0.0), (30, 1e-8)])
def test_passes_that_lie_on_each_other_do_not_shrink_the_spacing(passes, offset):
    """A nearest-neighbour spacing would be tiny where passes' samples nearly meet (docs/design.md)."""
    t = np.linspace(0.0, 2.0 * np.pi, 200, endpoint=False)
    q = np.vstack([np.column_stack((np.cos(t + k * offset), np.sin(t + k * offset))) for k in range(passes)])
    points, spacings = data_region(q + 1e-13 * np.random.default_rng(0).standard_normal(q.shape))  # rounding
    gap = 2.0 * np.sin(np.pi / 200)
    assert spacings.min() > 0.99 * gap - passes * offset
    midway = np.column_stack((np.cos(t + np.pi / 200), np.sin(t + np.pi / 200)))
    assert distances(points, spacings, midway).max() <= 0.51


def test_a_shuffled_half_orbit_still_warns_on_the_other_half():
    """Silent wrong answer 3: train_test_split shuffles, and the coverage used the row order."""
    gen = mm.SignalGenerator(lambda w: np.array([0.7 * w[1], -0.7 * w[0]]), lambda w: w[:1], [1.0, 0.0])
    duffing = mm.NonlinearSystem(lambda x, u: np.array([x[1], -0.3 * x[1] - x[0] - x[0] ** 3 + u[0]]),
                                 lambda x, u: x[:1], 2)
    period = 2.0 * np.pi / 0.7
    traj = mm.simulate(duffing, gen, np.linspace(60.0, 60.0 + period, 800))
    first = traj.t < 60.0 + period / 2
    rows = np.random.default_rng(0).permutation(int(first.sum()))  # train_test_split's shuffle
    est = mm.PolynomialMoment().fit(traj.omega[first][rows], traj.y[first, 0][rows])
    assert np.median(est.coverage(traj.omega[~first])) > 20
    with pytest.warns(mm.ExtrapolationWarning, match="PolynomialMoment.predict: 9[0-9]% of the"):
        est.predict(traj.omega[~first])


@pytest.mark.parametrize("name, extrapolated", [("s1", True), ("s1-periodic", False), ("s2", False)])
def test_s1_as_printed_is_extrapolated_and_the_others_are_not(name, extrapolated):
    """S1's test window lies on an arc the data window never visits (docs/design.md, F1)."""
    b = mm.benchmarks.get(name)
    data, test, _ = b.sample_run(0)
    est = mm.PolynomialMoment().fit(data)
    share = float(np.mean(est.coverage(test.omega) > EXTRAPOLATION_DISTANCE))
    rom = mm.ReducedModel(b.generator, est, b.delta)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", mm.ExtrapolationWarning)
        rom.steady_state_output(test.omega)
    fired = [w for w in caught if issubclass(w.category, mm.ExtrapolationWarning)]
    assert (share, len(fired)) == ((1.0, 1) if extrapolated else (0.0, 0))


def test_check_extrapolation_false_skips_the_warning_and_changes_no_number(lti_data):
    est = mm.PolynomialMoment(degree=1).fit(lti_data)
    outside = 40.0 * lti_data.omega[:20]
    with pytest.warns(mm.ExtrapolationWarning) as caught:
        warned = est.predict(outside)
    assert caught[0].filename == __file__  # the user's line, not the library's
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert np.array_equal(est.predict(outside, check_extrapolation=False), warned)


@pytest.mark.parametrize("call", ["steady_state_output", "simulate"])
def test_a_warning_through_the_reduced_model_points_at_the_users_line(lti, lti_data, call):
    est = mm.PolynomialMoment(degree=1).fit(lti_data)
    rom = mm.ReducedModel(lti.generator, est, np.array([1.0, 0.0]))
    with pytest.warns(mm.ExtrapolationWarning, match="PolynomialMoment.predict: 100% of the") as caught:
        if call == "steady_state_output":
            rom.steady_state_output(40.0 * lti_data.omega[:20])
        else:
            rom.simulate(np.linspace(0.0, 1.0, 20), np.zeros(20), [40.0, 0.0])
    assert [w.filename for w in caught] == [__file__]


def test_predict_checks_omega_once(lti_data):
    """One conversion and check of the states per call, not one per layer (task 3 of issue 20)."""
    from unittest import mock

    from momentmatch import _checks, data, rom, systems
    from momentmatch.estimators import base

    case = make_lti(strictly_proper=False)
    fitted = mm.PolynomialMoment(degree=1).fit(
        mm.collect_data(case.system, case.generator, (30.0, 40.0), 100))
    assert not fitted.strictly_proper_  # so q(w) = (w, l(w)) calls the generator too
    model = mm.ReducedModel(case.generator, fitted, np.array([1.0, 0.0]))
    checker = mock.Mock(wraps=_checks.as_float_array)
    with mock.patch.object(base, "as_float_array", checker), mock.patch.object(data, "as_float_array", checker), \
            mock.patch.object(systems, "as_float_array", checker), mock.patch.object(rom, "as_float_array", checker):
        for call in (fitted.predict, fitted.coverage, model.steady_state_output):
            checker.reset_mock()
            call(case.generator.omega0[None, :])
            assert [c.args[0] for c in checker.call_args_list] == ["omega"], call
        checker.reset_mock()
        mm.moment_input(case.generator.omega0[None, :], case.generator, False)  # a user's call checks, once
        assert [c.args[0] for c in checker.call_args_list] == ["omega"]
