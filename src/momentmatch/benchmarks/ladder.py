"""The RL ladder of Doebeli, Astolfi, Kalise, Moreschini, Scarciotti & Simard.

Source: "A polynomial approximation scheme for nonlinear model reduction by moment
matching", arXiv 2412.13371, Tests 3 and 4. The plant has ``n`` states,

    x' = T x - x∘x/2 - x∘x∘x/3 + e_1 u,    y = x_1,    T = tridiag(1, -2 kappa, 1),

with kappa = 1.1 and ∘ the entrywise product. Its linearization at 0 is ``T``, whose
eigenvalues ``-2 kappa + 2 cos(k pi / (n + 1))`` lie in [-4.2, -0.2]: the slowest
mode decays with time constant ``1 / (2 kappa - 2 cos(pi / (n + 1)))``, 5.0 s at
n = 100 and n = 1000. Every window below starts after 10 such time constants.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import sparse
from scipy.integrate import solve_ivp

from ..delta import ConstantDelta, design_delta
from ..systems import NonlinearSystem, SignalGenerator
from .base import N_TEST, Benchmark

#: Half the diagonal of T (the source's kappa).
KAPPA = 1.1

#: The source's harmonic generator: w' = alpha (w2, -w1), u = w2, from (0.2, 0.2).
HARMONIC_ALPHA = 2.0
HARMONIC_OMEGA0 = (0.2, 0.2)

#: The source's Van der Pol generator: w1' = alpha w2, w2' = alpha (-w1 + mu (1 - w1^2) w2), u = w2.
VDP_ALPHA = 1.0
VDP_MU = 0.25

#: The limit cycle's period, in s (``vdp_generator().period()``, checked by the tests).
VDP_PERIOD = 6.307688315602746

#: Angular frequencies of the five-tone generator: sqrt(1), sqrt(2), sqrt(3), sqrt(5), sqrt(7).
#: No ratio of two lies within 1e-3 of p/q for integers p, q <= 10 (tests/test_benchmarks.py).
FIVE_TONE_FREQUENCIES = tuple(math.sqrt(k) for k in (1, 2, 3, 5, 7))

#: u = FIVE_TONE_SCALE * (w_1 + w_3 + w_5 + w_7 + w_9), each oscillator started at (1, 0).
FIVE_TONE_SCALE = 0.25

#: Ten time constants of the slowest mode (5 s): the data start after them.
SETTLING = 50.0

#: The test window is the second half [t_max / 2, t_max] of a run, for Doebeli et al.'s metric.
T_MAX = 150.0


def ladder_matrix(n: int) -> sparse.csr_matrix:
    """``T = tridiag(1, -2 kappa, 1)`` of size ``n``: the plant's linearization at 0.

    Examples
    --------
    >>> from momentmatch.benchmarks.ladder import ladder_matrix
    >>> ladder_matrix(3).toarray()
    array([[-2.2,  1. ,  0. ],
           [ 1. , -2.2,  1. ],
           [ 0. ,  1. , -2.2]])
    """
    off = np.ones(n - 1)
    return sparse.diags([off, np.full(n, -2.0 * KAPPA), off], [-1, 0, 1], format="csr")


def ladder_f(x: np.ndarray, u: np.ndarray) -> np.ndarray:
    """``T x - x∘x/2 - x∘x∘x/3 + e_1 u``, with T applied by slices (no matrix is formed)."""
    dx = -2.0 * KAPPA * x - x * x / 2.0 - x * x * x / 3.0
    dx[:-1] += x[1:]
    dx[1:] += x[:-1]
    dx[0] += u[0]
    return dx


def ladder_jac(x: np.ndarray, _u: np.ndarray) -> sparse.csc_matrix:
    """The sparse Jacobian ``T - diag(x + x∘x)`` (3 n - 2 nonzeros)."""
    off = np.ones(x.size - 1)
    return sparse.diags([off, -2.0 * KAPPA - x - x * x, off], [-1, 0, 1], format="csc")


def _first(x: np.ndarray, _u: np.ndarray) -> np.ndarray:
    return x[:1].copy()


def ladder_system(n: int) -> NonlinearSystem:
    """The ``n``-state RL ladder, with its sparse Jacobian."""
    return NonlinearSystem(ladder_f, _first, n, jac=ladder_jac)


def slowest_time_constant(n: int) -> float:
    """``1 / (2 kappa - 2 cos(pi / (n + 1)))``: the time constant of T's slowest mode."""
    return 1.0 / (2.0 * KAPPA - 2.0 * math.cos(math.pi / (n + 1)))


def harmonic_generator(alpha: float = HARMONIC_ALPHA) -> SignalGenerator:
    """The source's oscillator ``w' = alpha (w2, -w1)``, ``u = w2``, from (0.2, 0.2)."""
    S = np.array([[0.0, alpha], [-alpha, 0.0]])
    return SignalGenerator(lambda w: S @ w, lambda w: w[1:2].copy(), np.array(HARMONIC_OMEGA0))


def _vdp(w: np.ndarray) -> np.ndarray:
    return VDP_ALPHA * np.array([w[1], -w[0] + VDP_MU * (1.0 - w[0] ** 2) * w[1]])


def vdp_limit_cycle_point() -> np.ndarray:
    """Where the Van der Pol limit cycle crosses ``w1 = 0`` upwards (``w2 > 0``).

    The source starts the generator at (0.2, 0.2), from which it only converges to
    the cycle; the data need the cycle itself. So it is integrated from (0.2, 0.2)
    for 300 s (DOP853, rtol 1e-12): with mu = 0.25 the cycle's Floquet multiplier
    is about exp(-mu T) ~ 0.2 a period, and 47 periods leave nothing of the
    approach. It then stops at the next upward crossing of ``w1 = 0``.
    """
    settle = solve_ivp(lambda _t, w: _vdp(w), (0.0, 300.0), [0.2, 0.2], method="DOP853", rtol=1e-12, atol=1e-14)

    def crossing(_t, w):
        return w[0]

    crossing.terminal, crossing.direction = True, 1.0
    to_section = solve_ivp(lambda _t, w: _vdp(w), (0.0, 20.0), settle.y[:, -1], method="DOP853", rtol=1e-12,
                           atol=1e-14, events=crossing)
    point = to_section.y_events[0][0].copy()
    point[0] = 0.0
    return point


#: :func:`vdp_limit_cycle_point`'s result, kept so that building the benchmark (and
#: ``momentmatch list``) does not integrate; tests/benchmarks/test_suite.py computes it again.
VDP_OMEGA0 = [0.0, 2.0110561218043106]

#: ``design_delta(vdp_generator())`` (a Nelder-Mead search of a second or two) and its
#: Floquet radius, kept for the same reason and checked by the same tests.
VDP_DELTA = [0.22212018227403313, 1.2092309649071744]
VDP_FLOQUET_RADIUS = 0.009999107368837228


def vdp_generator() -> SignalGenerator:
    """The source's Van der Pol generator, started on its limit cycle (``VDP_OMEGA0``)."""
    return SignalGenerator(_vdp, lambda w: w[1:2].copy(), np.array(VDP_OMEGA0))


def five_tone_generator() -> SignalGenerator:
    """Five harmonic oscillators at ``FIVE_TONE_FREQUENCIES`` (a 10-D state), ``u = FIVE_TONE_SCALE * sum w_odd``."""
    S = np.zeros((10, 10))
    for i, freq in enumerate(FIVE_TONE_FREQUENCIES):
        S[2 * i, 2 * i + 1], S[2 * i + 1, 2 * i] = freq, -freq
    omega0 = np.zeros(10)
    omega0[::2] = 1.0
    return SignalGenerator(lambda w: S @ w, lambda w: np.array([FIVE_TONE_SCALE * w[::2].sum()]), omega0)


def _ladder_benchmark(name: str, description: str, n: int, generator: SignalGenerator, data_window, n_samples: int,
                      noise_variance: float, x0_variance: float, max_gain: float = 10.0, delta=None) -> Benchmark:
    return Benchmark(
        name=name,
        description=description,
        system=ladder_system(n),
        generator=generator,
        delta=design_delta(generator, max_gain=max_gain) if delta is None else delta,
        noise_variance=noise_variance,
        x0_variance=x0_variance,
        data_window=data_window,
        n_samples=n_samples,
        test_times=np.linspace(T_MAX / 2.0, T_MAX, N_TEST),
        # Not stiff: T's eigenvalues lie in [-4.2, -0.2]. LSODA stays on Adams and needs
        # no Jacobian; sparse BDF is slower (bench/large_plants.py).
        solver={"method": "LSODA"},
        steady_data=True,
    )


def rl_ladder_benchmark(n: int) -> Benchmark:
    """``rl-ladder-<n>``: the RL ladder of ``n`` states and the source's harmonic generator (Tests 3-4).

    - Generator: ``w' = 2 (w2, -w1)`` from (0.2, 0.2), ``u = w2``: one tone of period pi s.
    - Data: N = 1500 on [50, 50 + 6 pi] s (after 10 time constants of the slowest
      mode, six periods).
    - Test: 10^4 points on [75, 150] s, the second half of a 150 s run.
    - Noise variance 5.2e-4: the output's variance over it is about 8.6 times that,
      S2's ratio. x0 ~ N(0, 0.01 I). delta: :func:`~momentmatch.design_delta`'s (the
      source's is not in our references).
    """
    return _ladder_benchmark(
        f"rl-ladder-{n}", f"RL ladder of Doebeli et al., {n} states, harmonic generator at 2 rad/s", n,
        harmonic_generator(), (SETTLING, SETTLING + 6.0 * math.pi), 1500, LADDER_NOISE[n], 0.01)


def rl_ladder_vdp_benchmark() -> Benchmark:
    """``rl-ladder-vdp``: the 100-state RL ladder driven by the source's Van der Pol generator.

    - Generator: ``w1' = w2``, ``w2' = -w1 + 0.25 (1 - w1^2) w2``, ``u = w2``, started
      on its limit cycle (period 6.3077 s; ``ladder.vdp_limit_cycle_point``).
    - Data: N = 1500 on [50, 50 + 3 T] s; test: 10^4 points on [75, 150] s.
    - Noise variance as ``rl-ladder-100``'s share of the output's variance (S2's
      ratio); x0 ~ N(0, 0.01 I); delta: :func:`~momentmatch.design_delta`'s, by
      Floquet analysis along the cycle.
    """
    generator = vdp_generator()
    return _ladder_benchmark(
        "rl-ladder-vdp", "RL ladder of Doebeli et al., 100 states, Van der Pol generator", 100, generator,
        (SETTLING, SETTLING + 3.0 * VDP_PERIOD), 1500, VDP_NOISE, 0.01,
        delta=ConstantDelta(VDP_DELTA, floquet_radius=VDP_FLOQUET_RADIUS))


def ladder_five_tone_benchmark() -> Benchmark:
    """``ladder-five-tone``: the 100-state RL ladder driven by five incommensurate tones (a 10-D generator).

    - Generator: oscillators at sqrt(1), sqrt(2), sqrt(3), sqrt(5) and sqrt(7) rad/s,
      each from (1, 0); ``u = 0.25 (w_1 + w_3 + w_5 + w_7 + w_9)``. The orbit is
      quasi-periodic, dense on a 5-torus: a longer window covers more of it.
    - Data: N = 3000 on [50, 350] s; test: 10^4 points on [75, 150] s, inside
      the data's span of time but not at its sample times.
    - Noise at S2's share of the output's variance; x0 ~ N(0, 0.01 I); delta by
      pole placement (:func:`~momentmatch.design_delta`).
    """
    return _ladder_benchmark(
        "ladder-five-tone", "RL ladder, 100 states, five incommensurate tones (10-D generator)", 100,
        five_tone_generator(), (SETTLING, 350.0), 3000, FIVE_TONE_NOISE, 0.01,
        # Ten placed poles need |delta| = 90; they sit at the tones' own frequencies,
        # 0.73 /s to the left, so the reduced model is no stiffer for it.
        max_gain=100.0)


#: Noise variances: the steady output's variance on the data window divided by 8.6, S2's
#: ratio (tests/test_benchmarks.py measures it).
LADDER_NOISE = {100: 5.2e-4, 1000: 5.2e-4}
VDP_NOISE = 4.4e-2
FIVE_TONE_NOISE = 2.4e-3
