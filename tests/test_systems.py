import numpy as np
import pytest
from scipy.integrate import quad

import momentmatch as mm


def zero_f(x, u):
    return -x


def zero_h(x, u):
    return x[:1]


class TestNonlinearSystemValidation:
    def test_f_not_zero_at_origin(self):
        with pytest.raises(mm.ValidationError, match=r"f\(0, 0\): expected 0"):
            mm.NonlinearSystem(lambda x, u: -x + 1.0, zero_h, 2)

    def test_h_not_zero_at_origin(self):
        with pytest.raises(mm.ValidationError, match=r"h\(0, 0\): expected 0"):
            mm.NonlinearSystem(zero_f, lambda x, u: x[:1] + 2.0, 2)

    def test_f_wrong_shape(self):
        with pytest.raises(mm.ValidationError, match=r"f: expected a result of shape \(2,\)"):
            mm.NonlinearSystem(lambda x, u: np.zeros(3), zero_h, 2)

    def test_h_wrong_shape(self):
        with pytest.raises(mm.ValidationError, match=r"h: expected a result of shape \(1,\)"):
            mm.NonlinearSystem(zero_f, lambda x, u: x, 2)

    def test_jac_wrong_shape(self):
        with pytest.raises(mm.ValidationError, match="jac: expected a result of shape"):
            mm.NonlinearSystem(zero_f, zero_h, 2, jac=lambda x, u: np.eye(3))

    def test_bad_dimension(self):
        with pytest.raises(mm.ValidationError, match="n_states: expected an integer >= 1"):
            mm.NonlinearSystem(zero_f, zero_h, 0)
        with pytest.raises(mm.ValidationError, match="n_inputs"):
            mm.NonlinearSystem(zero_f, zero_h, 2, n_inputs=1.5)

    def test_not_callable(self):
        with pytest.raises(mm.ValidationError, match="f: expected a callable"):
            mm.NonlinearSystem(3.0, zero_h, 2)

    def test_strictly_proper_claim_checked(self):
        with pytest.raises(mm.ValidationError, match="strictly_proper: h depends on u"):
            mm.NonlinearSystem(zero_f, lambda x, u: x[:1] + u, 2)
        sys_ = mm.NonlinearSystem(zero_f, lambda x, u: x[:1] + u, 2, strictly_proper=False)
        assert not sys_.strictly_proper

    def test_f_raising_is_reported(self):
        def broken(x, u):
            raise KeyError("boom")

        with pytest.raises(mm.ValidationError, match="f: calling it at the origin raised KeyError"):
            mm.NonlinearSystem(broken, zero_h, 2)


class TestSignalGeneratorValidation:
    def test_s_not_zero(self):
        with pytest.raises(mm.ValidationError, match=r"s\(0\): expected 0"):
            mm.SignalGenerator(lambda w: w + 1, lambda w: w[:1], [1.0, 0.0])

    def test_l_not_zero(self):
        with pytest.raises(mm.ValidationError, match=r"l\(0\): expected 0"):
            mm.SignalGenerator(lambda w: -w, lambda w: w[:1] + 1, [1.0, 0.0])

    def test_omega0_not_finite(self):
        with pytest.raises(mm.ValidationError, match="omega0: expected finite values"):
            mm.SignalGenerator(lambda w: -w, lambda w: w[:1], [np.nan, 0.0])

    def test_omega0_wrong_ndim(self):
        with pytest.raises(mm.ValidationError, match="omega0: expected a 1-D array"):
            mm.SignalGenerator(lambda w: -w, lambda w: w[:1], [[1.0, 0.0]])

    def test_omega0_zero_would_give_a_zero_input(self):
        with pytest.raises(mm.ValidationError, match="omega0: expected a non-zero initial state"):
            mm.SignalGenerator(lambda w: np.array([w[1], -w[0]]), lambda w: w[:1], [0.0, 0.0])

    def test_omega0_of_the_wrong_size_names_the_size(self):
        matrix = np.array([[0.0, 1.0], [-1.0, 0.0]])
        with pytest.raises(mm.ValidationError, match=r"^omega0: has shape \(3,\), and s failed on a state of that shape"):
            mm.SignalGenerator(lambda w: matrix @ w, lambda w: w[:1], [1.0, 0.0, 0.0])

    def test_s_wrong_shape(self):
        with pytest.raises(mm.ValidationError, match=r"s: expected a result of shape \(2,\)"):
            mm.SignalGenerator(lambda w: np.zeros(3), lambda w: w[:1], [1.0, 0.0])

    def test_scalar_input_accepted(self):
        gen = mm.SignalGenerator(lambda w: np.array([w[1], -w[0]]), lambda w: 2.0 * w[0], [1.0, 0.0])
        assert gen.n_inputs == 1
        np.testing.assert_array_equal(gen.input(np.array([[1.0, 2.0], [3.0, 4.0]])), [[2.0], [6.0]])

    def test_inputs_mismatch_in_simulate(self, lti):
        gen2 = mm.SignalGenerator(lambda w: np.array([w[1], -w[0]]), lambda w: w, [1.0, 0.0])
        with pytest.raises(mm.ValidationError, match="generator: l\\(w\\) has 2 inputs"):
            mm.simulate(lti.system, gen2, [0.0, 1.0])


class TestGeneratorInvariants:
    def test_s1_radius_conserved_along_simulate(self):
        """The S1 generator keeps w1^2 + w2^2 constant (docs/design.md, "F1"): radius 1.063 to 1e-6."""
        b = mm.benchmarks.get("s1")
        traj = mm.simulate(b.system, b.generator, np.linspace(0.0, 25.0, 2001), b.sample_x0(0), **b.solver)
        radius = np.hypot(traj.omega[:, 0], traj.omega[:, 1])
        assert radius[0] == pytest.approx(np.hypot(0.8, 0.7))
        assert np.max(np.abs(radius - radius[0])) < 1e-6
        assert radius[0] == pytest.approx(1.063, abs=5e-4)

    def test_s2_lotka_volterra_invariant(self):
        """S2's generator is Lotka-Volterra: V = 3/4 w1 - 1/5 ln w1 + 5/3 w2 - 4/3 ln w2 is conserved."""
        b = mm.benchmarks.get("s2")
        traj = mm.simulate(b.system, b.generator, np.linspace(0.0, 200.0, 4001), b.sample_x0(1), **b.solver)
        w1, w2 = traj.omega.T
        invariant = 0.75 * w1 - 0.2 * np.log(w1) + 5 / 3 * w2 - 4 / 3 * np.log(w2)
        assert np.ptp(invariant) < 1e-6

    def test_s1_period_matches_quadrature(self):
        """On the circle of radius r, theta' = -(1 + w1 cos(w2) sin(w1^2)): T is a closed integral."""
        gen = mm.benchmarks.get("s1").generator
        r = float(np.linalg.norm(gen.omega0))

        def dt_dtheta(theta):
            w1, w2 = r * np.cos(theta), r * np.sin(theta)
            return 1.0 / (1.0 + w1 * np.cos(w2) * np.sin(w1**2))

        expected, _ = quad(dt_dtheta, 0.0, 2 * np.pi, epsabs=1e-13, epsrel=1e-13)
        assert gen.period() == pytest.approx(expected, rel=1e-8)
        assert expected == pytest.approx(15.72, abs=0.01)

    def test_harmonic_period(self, lti):
        from closed_forms import FREQUENCY

        assert lti.generator.period() == pytest.approx(2 * np.pi / FREQUENCY, rel=1e-9)

    @pytest.mark.parametrize("frequency", [0.05, 0.3])
    def test_a_period_beyond_the_first_horizons_is_found(self, frequency):
        """The search doubles its horizon (16, 32, 64, 128 s) until the orbit returns."""
        gen = mm.SignalGenerator(lambda w: frequency * np.array([w[1], -w[0]]), lambda w: w[:1], [1.0, 0.0])
        assert gen.period() == pytest.approx(2 * np.pi / frequency, rel=1e-9)
        with pytest.raises(mm.ValidationError, match="does not return to omega0 within t_max=100"):
            mm.SignalGenerator(lambda w: 0.05 * np.array([w[1], -w[0]]), lambda w: w[:1], [1.0, 0.0]).period(t_max=100)

    def test_equilibrium_has_no_period(self):
        gen = mm.SignalGenerator(lambda w: np.array([w[1], -w[0]]) * 0.0, lambda w: w[:1], [1.0, 0.0])
        with pytest.raises(mm.ValidationError, match="omega0: is an equilibrium"):
            gen.period()

    def test_decaying_generator_has_no_period(self):
        gen = mm.SignalGenerator(lambda w: np.array([w[1], -w[0]]) - 0.1 * w * (1.0 + w[0] ** 2), lambda w: w[:1],
                                 [1.0, 0.0])  # nonlinear: a linear one is refused as it is made
        with pytest.raises(mm.ValidationError, match="does not return to omega0"):
            gen.period(t_max=50.0)
