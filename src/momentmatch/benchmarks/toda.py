"""The tethered Toda lattice (Chaturantabut, Beattie & Gugercin 2016, Section 3.4; pyMOR's ph_nonlinear demo).

With ``n`` particles the state is ``x = (q, p)``, 2 n states, and

    H(q, p) = 1/2 sum p_i^2 + sum_{i<n} exp(q_i - q_{i+1}) + exp(q_n) - q_1 - n,
    q' = p,    p' = -grad_q H(q) - gamma p + e_1 u,    y = p_1,

so that ``dH/dt = -gamma |p|^2 + p_1 u`` (a port-Hamiltonian system). The potential
is written with ``expm1`` so that the origin is an equilibrium to the last bit.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import sparse

from ..delta import design_delta
from ..systems import NonlinearSystem, SignalGenerator
from .base import N_TEST, Benchmark

#: Damping, as in pyMOR's demo.
GAMMA = 0.1

#: The harmonic generator: w' = FREQUENCY (w2, -w1) from (AMPLITUDE, 0), u = w1.
FREQUENCY = 1.0
AMPLITUDE = 0.5


def grad_potential(q: np.ndarray) -> np.ndarray:
    """``grad_q`` of ``sum_{i<n} exp(q_i - q_{i+1}) + exp(q_n) - q_1``, exact 0 at q = 0."""
    spring = np.expm1(q[:-1] - q[1:])  # exp(q_i - q_{i+1}) - 1
    grad = np.empty_like(q)
    grad[0] = spring[0] if q.size > 1 else 0.0
    grad[1:-1] = spring[1:] - spring[:-1]
    grad[-1] = np.expm1(q[-1]) - (spring[-1] if q.size > 1 else 0.0)
    return grad


def hamiltonian(x: np.ndarray) -> float:
    """``H(q, p)``, as ``1/2 |p|^2 + sum_{i<n} (expm1(d_i) - d_i) + expm1(q_n) - q_n``, ``d_i = q_i - q_{i+1}``."""
    n = x.size // 2
    q, p = x[:n], x[n:]
    d = q[:-1] - q[1:]
    return float(0.5 * p @ p + np.sum(np.expm1(d) - d) + np.expm1(q[-1]) - q[-1])


def toda_system(n: int) -> NonlinearSystem:
    """The lattice of ``n`` particles (``2 n`` states), with its sparse Jacobian."""

    def f(x: np.ndarray, u: np.ndarray) -> np.ndarray:
        q, p = x[:n], x[n:]
        dp = -grad_potential(q) - GAMMA * p
        dp[0] += u[0]
        return np.concatenate((p, dp))

    def jac(x: np.ndarray, _u: np.ndarray) -> sparse.csc_matrix:
        q = x[:n]
        spring = np.exp(q[:-1] - q[1:])
        main = np.zeros(n)
        main[:-1] += spring
        main[1:] += spring
        main[-1] += np.exp(q[-1])
        hessian = sparse.diags([-spring, main, -spring], [-1, 0, 1])
        return sparse.bmat([[None, sparse.identity(n)], [-hessian, -GAMMA * sparse.identity(n)]], format="csc")

    return NonlinearSystem(f, lambda x, _u: x[n:n + 1].copy(), 2 * n, jac=jac)


def slowest_decay_rate(n: int) -> float:
    """The slowest mode's decay rate of the linearization, from the smallest eigenvalue of its stiffness.

    The stiffness ``Q = tridiag(-1, 2, -1)`` with ``Q_11 = 1`` has smallest eigenvalue
    ``lambda = 4 sin^2(pi / (2 (2 n + 1)))``, about ``(pi / (2 n + 1))^2``; its mode obeys
    ``s^2 + gamma s + lambda = 0`` and decays at ``(gamma - sqrt(gamma^2 - 4 lambda)) / 2``
    when overdamped (``lambda < gamma^2 / 4``), about ``lambda / gamma``, else at ``gamma / 2``.
    """
    lam = 4.0 * math.sin(math.pi / (2.0 * (2 * n + 1))) ** 2
    disc = GAMMA**2 - 4.0 * lam
    return (GAMMA - math.sqrt(disc)) / 2.0 if disc > 0 else GAMMA / 2.0


def harmonic_generator() -> SignalGenerator:
    S = np.array([[0.0, FREQUENCY], [-FREQUENCY, 0.0]])
    return SignalGenerator(lambda w: S @ w, lambda w: w[:1].copy(), np.array([AMPLITUDE, 0.0]))


def toda_benchmark(n: int) -> Benchmark:
    """``toda-<n>``: the tethered Toda lattice of ``n`` particles under a harmonic input (module docstring).

    - Generator: ``w' = (w2, -w1)`` from (0.5, 0), ``u = w1``: 1 rad/s, below the
      lattice's band edge of 2 rad/s. At amplitude 0.5 the output is clearly
      nonlinear: M1 of degree 1 scores a Fit of 0.85 on the noise-free test window.
    - Slow modes: the stiffness ``Q`` of the linearization has smallest eigenvalue
      about ``(pi / (2 n + 1))^2``; at n = 100 that mode is overdamped and decays with
      time constant 399 s (``toda.slowest_decay_rate``). The input at the free end
      excites it weakly at ``p_1``: measured (``bench/toda_decay.py``), ``|y - y_ss|``
      from x0 ~ N(0, 0.01 I) is 7e-5 at 200 s and 1e-5 at 1000 s, a ten-thousandth of
      the noise's standard deviation. So the data start at 1000 s.
    - Data: N = 1500 on [1000, 1000 + 16 pi] s (8 periods); test: 10^4 points on the
      2 periods after it.
    - Noise variance 1.4e-2, the steady output's variance over 8.6 (S2's ratio);
      x0 ~ N(0, 0.01 I); delta by pole placement (:func:`~momentmatch.design_delta`).
    """
    generator = harmonic_generator()
    start = DATA_START[n]
    period = 2.0 * math.pi / FREQUENCY
    return Benchmark(
        name=f"toda-{n}",
        description=f"Tethered Toda lattice, {n} particles ({2 * n} states), harmonic input",
        system=toda_system(n),
        generator=generator,
        delta=design_delta(generator),
        noise_variance=NOISE_VARIANCE[n],
        x0_variance=0.01,
        data_window=(start, start + 8.0 * period),
        n_samples=1500,
        test_times=np.linspace(start + 8.0 * period, start + 10.0 * period, N_TEST),
        # Not stiff (eigenvalues of the linearization within 0.05 of the imaginary axis, up
        # to 2 rad/s): DOP853 takes fewer steps than LSODA's Adams at rtol 1e-9 and agrees
        # with it to 3e-9 (bench/large_plants.py).
        solver={"method": "DOP853"},
        steady_data=True,
    )


DATA_START = {100: 1000.0}
NOISE_VARIANCE = {100: 1.4e-2}
