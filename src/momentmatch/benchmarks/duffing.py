"""A Duffing oscillator driven by two incommensurate tones: a quasi-periodic steady state.

    x'' + 0.3 x' + x + x^3 = u,    y = x,

in the states (x, x'). The generator is two harmonic oscillators at 1 and sqrt(2)
rad/s (a 4-D state), with ``u = w_1 + w_3``. Their ratio is irrational, so the
orbit never closes: it fills a 2-torus in the generator's 4-D state space.
The linearization's poles, ``-0.15 +- 0.99 i``, give a time constant of 6.67 s.
"""

from __future__ import annotations

import math

import numpy as np

from ..delta import design_delta
from ..systems import NonlinearSystem, SignalGenerator
from .base import N_TEST, Benchmark

DAMPING = 0.3

#: The two tones' angular frequencies, in rad/s.
FREQUENCIES = (1.0, math.sqrt(2.0))

#: Each oscillator starts at (TONE_AMPLITUDE, 0).
TONE_AMPLITUDE = 0.5

#: 10 time constants of the linearization (1 / 0.15 s each).
SETTLING = 10.0 / (DAMPING / 2.0)

#: The steady output's variance on the data window (0.59) over 8.6, S2's ratio.
NOISE_VARIANCE = 6.9e-2


def duffing_f(x: np.ndarray, u: np.ndarray) -> np.ndarray:
    """``(x2, -0.3 x2 - x1 - x1^3 + u)``."""
    return np.array([x[1], -DAMPING * x[1] - x[0] - x[0] ** 3 + u[0]])


def duffing_jac(x: np.ndarray, _u: np.ndarray) -> np.ndarray:
    return np.array([[0.0, 1.0], [-1.0 - 3.0 * x[0] ** 2, -DAMPING]])


def two_tone_generator() -> SignalGenerator:
    """Oscillators at 1 and sqrt(2) rad/s, each from (TONE_AMPLITUDE, 0); ``u = w_1 + w_3``."""
    S = np.zeros((4, 4))
    for i, freq in enumerate(FREQUENCIES):
        S[2 * i, 2 * i + 1], S[2 * i + 1, 2 * i] = freq, -freq
    omega0 = np.array([TONE_AMPLITUDE, 0.0, TONE_AMPLITUDE, 0.0])
    return SignalGenerator(lambda w: S @ w, lambda w: np.array([w[0] + w[2]]), omega0)


def duffing_two_tone_benchmark() -> Benchmark:
    """``duffing-two-tone``: the Duffing oscillator under two incommensurate tones (module docstring).

    - Data: N = 3000 on [66.7, 266.7] s, after 10 time constants; 200 s cover the
      torus with passes about 0.2 rad apart in the slower tone's phase.
    - Test: 10^4 points on [266.7, 316.7] s, after the data.
    - Noise at S2's share of the output's variance; x0 ~ N(0, 0.1 I); delta by pole
      placement (:func:`~momentmatch.design_delta`).
    """
    generator = two_tone_generator()
    end = SETTLING + 200.0
    return Benchmark(
        name="duffing-two-tone",
        description="Duffing oscillator, two tones at 1 and sqrt(2) rad/s (4-D generator, quasi-periodic)",
        system=NonlinearSystem(duffing_f, lambda x, _u: x[:1].copy(), 2, jac=duffing_jac),
        generator=generator,
        delta=design_delta(generator),
        noise_variance=NOISE_VARIANCE,
        x0_variance=0.1,
        data_window=(SETTLING, end),
        n_samples=3000,
        test_times=np.linspace(end, end + 50.0, N_TEST),
        solver={"method": "LSODA"},
        steady_data=True,
    )
