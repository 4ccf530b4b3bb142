"""The paper's benchmarks (Section 6).

``s1`` is the nonlinear RC ladder exactly as printed, ``s2`` the spring-mass-damper,
and ``s1-periodic`` is S1 with its test window moved one generator period later,
onto the arc the data cover (docs/design.md, "F1").
"""

from __future__ import annotations

from dataclasses import replace
from functools import lru_cache

import numpy as np

from ..systems import NonlinearSystem, SignalGenerator
from .base import N_TEST, Benchmark

# --- S1: nonlinear RC ladder (MORwiki model 1) -------------------------------------

RC_LADDER_STATES = 25


def _g(v: np.ndarray) -> np.ndarray:
    """Diode characteristic g(v) = v + exp(40 v) - 1, with expm1 so that g(0) = 0 exactly."""
    return v + np.expm1(40.0 * v)


def _dg(v: np.ndarray) -> np.ndarray:
    return 1.0 + 40.0 * np.exp(40.0 * v)


def rc_ladder_f(x: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Vector field of S1: ``x1' = -g(x1) - g(x1-x2) + u``, ..., ``x25' = g(x24-x25)``.

    Examples
    --------
    >>> import numpy as np
    >>> from momentmatch.benchmarks import rc_ladder_f
    >>> rc_ladder_f(np.zeros(25), np.array([1.0]))[:3]     # only the first node is driven
    array([1., 0., 0.])
    """
    flow = _g(x[:-1] - x[1:])  # current through the diode between node i and i+1
    dx = np.empty_like(x)
    dx[0] = -_g(x[0]) - flow[0] + u[0]
    dx[1:-1] = flow[:-1] - flow[1:]
    dx[-1] = flow[-1]
    return dx


def rc_ladder_jac(x: np.ndarray, _u: np.ndarray) -> np.ndarray:
    """Tridiagonal Jacobian ``df/dx`` of S1.

    Examples
    --------
    >>> import numpy as np
    >>> from momentmatch.benchmarks import rc_ladder_f, rc_ladder_jac
    >>> x = np.linspace(0.0, 0.01, 25)
    >>> J = rc_ladder_jac(x, np.zeros(1))
    >>> J.shape, bool(np.count_nonzero(np.triu(J, 2)) == 0)     # tridiagonal
    ((25, 25), True)
    >>> e = np.eye(25)[3] * 1e-7                                  # agrees with a finite difference
    >>> bool(np.allclose((rc_ladder_f(x + e, np.zeros(1)) - rc_ladder_f(x, np.zeros(1))) / 1e-7, J[:, 3], atol=1e-4))
    True
    """
    slope = _dg(x[:-1] - x[1:])
    jac = np.zeros((x.size, x.size))
    idx = np.arange(x.size - 1)
    jac[idx, idx] -= slope          # d flow_i / d x_i leaves node i
    jac[idx, idx + 1] += slope      # ... and is pushed by node i+1
    jac[idx + 1, idx] += slope      # flow_i enters node i+1
    jac[idx + 1, idx + 1] -= slope
    jac[0, 0] -= _dg(x[0])
    return jac


def _rc_ladder_h(x: np.ndarray, _u: np.ndarray) -> np.ndarray:
    return x[:1].copy()


def _s1(w: np.ndarray) -> np.ndarray:
    c = np.cos(w[1]) * np.sin(w[0] ** 2)
    return np.array([w[1] + w[1] * w[0] * c, -w[0] - w[0] ** 2 * c])


def _l1(w: np.ndarray) -> np.ndarray:
    return np.array([5.0 * w[1]])


def _delta1(w: np.ndarray) -> np.ndarray:
    return np.array([10.0 * w[0] ** 2, 10.0])


@lru_cache(maxsize=None)
def s1_benchmark() -> Benchmark:
    """S1 as printed: the nonlinear RC ladder (MORwiki model 1), 25 states (one object, shared by s1-periodic)."""
    return Benchmark(
        name="s1",
        description="S1: nonlinear RC ladder, 25 states, as printed (test window [10, 15])",
        system=NonlinearSystem(rc_ladder_f, _rc_ladder_h, RC_LADDER_STATES, jac=rc_ladder_jac),
        generator=SignalGenerator(_s1, _l1, np.array([0.8, 0.7])),
        delta=_delta1,
        noise_variance=2.5e-4,
        x0_variance=0.004,
        data_window=(2.0, 7.0),
        n_samples=1500,
        test_times=np.linspace(10.0, 15.0, N_TEST),
        # Stiff (g' reaches 40 e^{40 v}). LSODA runs BDF with the analytic Jacobian
        # once it detects stiffness: at rtol 1e-9 faster than scipy's BDF and at least
        # as accurate (bench/simulation_time.py; docs/performance.md has the figures).
        solver={"method": "LSODA"},
        steady_data=True,
    )


def s1_periodic_benchmark() -> Benchmark:
    """S1 with its test window one generator period after the data window (docs/design.md, "F1")."""
    s1 = s1_benchmark()
    period = s1.generator.period()
    t0, t1 = s1.data_window
    return replace(
        s1,
        name="s1-periodic",
        description=(
            f"S1 with the test window one generator period (T={period:.4f} s) after the data "
            f"window: [{t0 + period:.3f}, {t1 + period:.3f}]"
        ),
        test_times=np.linspace(t0 + period, t1 + period, N_TEST),
    )


# --- S2: nonlinear spring-mass-damper (Ionescu & Astolfi 2013) ----------------------

def _s2_f(x: np.ndarray, u: np.ndarray) -> np.ndarray:
    return np.array([x[2], x[3] + u[0], x[1] - 2.0 * x[0], x[0] - x[1] + x[3] * (u[0] - x[3] ** 2 - 1.0)])


def _s2_jac(x: np.ndarray, u: np.ndarray) -> np.ndarray:
    return np.array([
        [0.0, 0.0, 1.0, 0.0],
        [0.0, 0.0, 0.0, 1.0],
        [-2.0, 1.0, 0.0, 0.0],
        [1.0, -1.0, 0.0, u[0] - 3.0 * x[3] ** 2 - 1.0],
    ])


def _s2_h(x: np.ndarray, _u: np.ndarray) -> np.ndarray:
    return np.array([x[3] ** 2 + x[1] - x[0]])


def _s2(w: np.ndarray) -> np.ndarray:
    return np.array([4.0 / 3.0 * w[0] - 5.0 / 3.0 * w[0] * w[1], -0.2 * w[1] + 0.75 * w[0] * w[1]])


def _l2(w: np.ndarray) -> np.ndarray:
    return w[:1].copy()


_DELTA2 = np.array([7.0 / 3.0, 1.0])


def _delta2(_w: np.ndarray) -> np.ndarray:
    return _DELTA2.copy()


def s2_benchmark() -> Benchmark:
    """S2: the nonlinear spring-mass-damper of Ionescu & Astolfi (2013), 4 states."""
    return Benchmark(
        name="s2",
        description="S2: nonlinear spring-mass-damper, 4 states, Lotka-Volterra generator",
        system=NonlinearSystem(_s2_f, _s2_h, 4, jac=_s2_jac),
        generator=SignalGenerator(_s2, _l2, np.array([1.0, 1.0])),
        delta=_delta2,
        noise_variance=1.5e-2,
        x0_variance=2.0,
        data_window=(400.0, 450.0),
        n_samples=1500,
        test_times=np.linspace(600.0, 710.0, N_TEST),
        solver={"method": "LSODA"},
        steady_data=True,
    )


