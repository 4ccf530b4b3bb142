"""design_delta and the Floquet radius of the reduced model (8) (docs/design.md, "Designing delta")."""

import numpy as np
import pytest
from scipy.signal import place_poles

import momentmatch as mm


def test_the_floquet_radius_explains_f2_and_design_delta_fixes_it():
    b = mm.benchmarks.get("s2")
    assert mm.floquet_radius(b.generator, b.delta) == pytest.approx(2.505, abs=1e-3)  # F2: repels
    assert mm.floquet_radius(b.generator, [2.0, 0.0]) == pytest.approx(0.145, abs=1e-3)
    delta = mm.design_delta(b.generator)
    assert isinstance(delta, mm.ConstantDelta) and delta.floquet_radius <= 1.01e-2
    assert np.linalg.norm(delta.value) <= 10.0
    assert mm.floquet_radius(b.generator, delta.value) == pytest.approx(delta.floquet_radius, rel=1e-6)
    moment = lambda w: w[:, :1]  # noqa: E731 - attractivity does not involve the moment
    assert mm.ReducedModel(b.generator, moment, delta).is_attractive(700.0)
    assert not mm.ReducedModel(b.generator, moment, b.delta).is_attractive(700.0)


def test_a_tighter_target_is_met_within_the_gain_bound():
    b = mm.benchmarks.get("s2")
    tight = mm.design_delta(b.generator, radius=1e-4)
    assert tight.floquet_radius <= 1.01e-4
    small = mm.design_delta(b.generator, max_gain=0.05)  # the target is out of reach: the best within the bound
    assert np.linalg.norm(small.value) <= 0.05 + 1e-12 and 1e-2 < small.floquet_radius < 1.0


def test_a_linear_generator_of_two_tones_is_pole_placement():
    S = np.array([[0, 1.0, 0, 0], [-1.0, 0, 0, 0], [0, 0, 0, 2.5], [0, 0, -2.5, 0]])
    L = np.array([[1.0, 0, 1.0, 0]])
    gen = mm.SignalGenerator(lambda w: S @ w, lambda w: L @ w, np.array([1.0, 0.0, 0.5, 0.0]))
    delta = mm.design_delta(gen, radius=1e-2)
    period = 2 * np.pi  # the slower tone's
    rate = -np.log(1e-2) / period
    poles = np.linalg.eigvals(S) - rate  # several tones: S's own eigenvalues, shifted by -rate
    expected = place_poles(S.T, L.T, poles).gain_matrix.T[:, 0]
    np.testing.assert_allclose(delta.value, expected, rtol=1e-10)
    placed = np.linalg.eigvals(S - delta.value[:, None] @ L)
    np.testing.assert_allclose(placed[np.argsort(placed.imag)], poles[np.argsort(poles.imag)], rtol=1e-8)
    assert delta.floquet_radius == pytest.approx(np.exp(poles.real.max() * period), rel=1e-8)


def test_generators_no_delta_can_serve_are_refused():
    S = np.array([[0, 1.0], [-1.0, 0]])
    blind = mm.SignalGenerator(lambda w: S @ w, lambda w: 0.0 * w[:1], np.array([1.0, 0.0]))
    with pytest.raises(mm.ValidationError, match="generator: its state is not observable through l"):
        mm.design_delta(blind)
    two = np.array([[0, 1.0, 0, 0], [-1.0, 0, 0, 0], [0, 0, 0, 1.0], [0, 0, -1.0, 0]])
    same_tone = mm.SignalGenerator(lambda w: two @ w, lambda w: w[:1] + w[2:3], np.array([1.0, 0.0, 1.0, 0.0]))
    with pytest.raises(mm.ValidationError, match="not observable"):  # two identical tones through one sum
        mm.design_delta(same_tone)
    spiral = mm.SignalGenerator(lambda w: np.array([w[1] - 0.01 * w[0] ** 3, -w[0]]), lambda w: w[:1],
                                np.array([1.0, 0.0]))
    with pytest.raises(mm.ValidationError, match="generator: its orbit from omega0 is not periodic"):
        mm.design_delta(spiral)
    with pytest.raises(mm.ValidationError, match="radius: expected a target below 1"):
        mm.design_delta(mm.benchmarks.get("s2").generator, radius=2.0)


def test_the_study_records_both_radii():
    from momentmatch.study.runner import Task, run_seed, run_task

    record = run_task(Task("s2", "m1", 0, run_seed(0, "s2", 0))).record
    assert record.rom_attractive is False and record.floquet_radius == pytest.approx(2.505, abs=1e-3)
    assert record.designed_floquet_radius <= 1.01e-2


def test_one_period_shrinks_every_error_to_the_target():
    """The target bounds the monodromy's norm too: a non-normal one would let the error grow first."""
    b = mm.benchmarks.get("s1")
    delta = mm.design_delta(b.generator)
    rom = mm.ReducedModel(b.generator, lambda w: w[:, :1], delta)
    report = rom.attractivity(b.generator.period(), seed=0)
    assert report.final_error <= 1.5e-2 * report.initial_error


def test_the_radius_of_a_design_is_the_one_floquet_radius_computes():
    S = np.array([[0, 1.0, 0, 0], [-1.0, 0, 0, 0], [0, 0, 0, 2.5], [0, 0, -2.5, 0]])
    L = np.array([[1.0, 0, 1.0, 0]])
    gen = mm.SignalGenerator(lambda w: S @ w, lambda w: L @ w, np.array([1.0, 0.0, 0.5, 0.0]))
    delta = mm.design_delta(gen)
    assert mm.floquet_radius(gen, delta.value) == pytest.approx(delta.floquet_radius, rel=1e-12)
    two_inputs = mm.SignalGenerator(lambda w: S @ w, lambda w: np.array([w[0], w[2]]), np.array([1.0, 0, 0.5, 0]))
    with pytest.raises(mm.ValidationError, match=r"delta: expected shape \(4, 2\) at omega0 .* got \(4,\)"):
        mm.floquet_radius(two_inputs, np.ones(4))
