"""The reduced model driven by a sampled input: time against a callable u, error against a reference.

    python bench/sampled_input.py [--repeats 5]

The set-up of a lab log: the reduced model (8) of a Duffing oscillator
x'' + 0.3 x' + x + x^3 = u (M1 on its steady state, design_delta's gain), driven by
a u log of 1502 samples at uniform-random times on [0, 70] s, cos(0.7 t) plus noise
of standard deviation 0.01. Each way of simulating it is timed (median of
--repeats, default tolerances) as a ratio to the same simulation with u given as
the callable cos(0.7 t), in the same run:

- the default, u held linear between samples: for this linear generator and
  constant delta the exact first-order hold;
- the same hold integrated by Dormand-Prince on the sample grid, the scheme for
  nonlinear generators or a delta that depends on xi (delta passed as a function);
- a cubic spline through the samples, integrated by LSODA;
- the linear hold given to LSODA as a callable (SampledInput), the way it ran before.

Errors are against a tight-tolerance solution of the same linear hold (DOP853
restarted at every sample, rtol 1e-13), as max |xi - xi_ref| / max |xi_ref|. The
same is measured on S2's Lotka-Volterra generator, which is nonlinear. Last, the
Fit (17) of each interpolation's output against the plant's for t >= 60.
"""

from __future__ import annotations

import argparse
import time
import warnings

import numpy as np
from scipy.integrate import solve_ivp

import momentmatch as mm
from momentmatch.rom import SampledInput

DUFFING = mm.NonlinearSystem(lambda x, u: np.array([x[1], -0.3 * x[1] - x[0] - x[0] ** 3 + u[0]]),
                             lambda x, u: x[:1], 2)
TONE = mm.SignalGenerator(lambda w: np.array([0.7 * w[1], -0.7 * w[0]]), lambda w: w[:1], np.array([1.0, 0.0]))


def median_seconds(call, repeats: int) -> tuple[float, object]:
    times, out = [], None
    for _ in range(repeats):
        start = time.perf_counter()
        out = call()
        times.append(time.perf_counter() - start)
    return float(np.median(times)), out


def reference(rom: mm.ReducedModel, t: np.ndarray, u: np.ndarray, xi0: np.ndarray) -> np.ndarray:
    """The linear hold, DOP853 restarted at every sample at rtol 1e-13: slow, and independent of the package's schemes."""
    xi = [np.asarray(xi0, dtype=float)]
    for k in range(t.size - 1):
        slope = (u[k + 1] - u[k]) / (t[k + 1] - t[k])
        sol = solve_ivp(lambda tau, x: rom.vector_field(x, u[k] + slope * (tau - t[k])), (t[k], t[k + 1]), xi[-1],
                        method="DOP853", rtol=1e-13, atol=1e-15)
        xi.append(sol.y[:, -1])
    return np.array(xi)


def error(xi: np.ndarray, truth: np.ndarray) -> float:
    return float(np.max(np.abs(xi - truth)) / np.max(np.abs(truth)))


def log(generator: mm.SignalGenerator, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """1502 samples of l(w(t)) at uniform-random times on [0, 70] s (and both ends), with noise of 0.01."""
    rng = np.random.default_rng(seed)
    t = np.r_[0.0, np.sort(rng.uniform(0.0, 70.0, 1500)), 70.0]
    clean = mm.simulate(mm.NonlinearSystem(lambda x, u: -x, lambda x, u: x, 1), generator, t).u[:, 0]
    return t, clean + 0.01 * rng.standard_normal(t.size)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    mm.runtime.configure(blas_threads=1)
    warnings.simplefilter("ignore", mm.MomentMatchWarning)
    data = mm.collect_data(DUFFING, TONE, (60.0, 100.0), 1500, noise_variance=1e-6, rng=0)
    delta = mm.design_delta(TONE)
    rom = mm.ReducedModel(TONE, mm.PolynomialMoment().fit(data), delta)
    as_function = mm.ReducedModel(TONE, rom.moment, lambda xi: delta.value)  # not a ConstantDelta: the grid scheme
    t, u = log(TONE)
    xi0 = TONE.omega0

    def callable_u(tau):
        return np.array([np.cos(0.7 * tau)])

    base, _ = median_seconds(lambda: rom.simulate(t, callable_u, xi0), args.repeats)
    truth = reference(rom, t, u, xi0)
    rows = [("linear hold, exact (default)", lambda: rom.simulate(t, u, xi0)),
            ("linear hold, Dormand-Prince on the grid", lambda: as_function.simulate(t, u, xi0)),
            ("cubic spline, LSODA", lambda: rom.simulate(t, u, xi0, interpolation="cubic")),
            ("linear hold as a callable, LSODA (before)", lambda: rom.simulate(t, SampledInput(t, u[:, None], "linear"),
                                                                              xi0))]
    print(f"Duffing's reduced model, harmonic generator, u log of {t.size} samples; callable u: {1e3 * base:.1f} ms "
          f"(median of {args.repeats})")
    print("| u | time | x callable u | error against the linear-hold reference |\n| --- | ---: | ---: | ---: |")
    outputs = {}
    for label, call in rows:
        seconds, out = median_seconds(call, args.repeats if "before" not in label else max(1, args.repeats // 2))
        outputs[label] = out
        print(f"| {label} | {1e3 * seconds:.1f} ms | {seconds / base:.2f} | {error(out.xi, truth):.2e} |", flush=True)

    plant = mm.simulate(DUFFING, TONE, t)
    late = t >= 60.0
    for label in ("linear hold, exact (default)", "cubic spline, LSODA"):
        print(f"Fit (17) against the plant for t >= 60, {label}: "
              f"{mm.fit_index(plant.y[late], outputs[label].y[late]):.4f}")

    s2 = mm.benchmarks.get("s2")
    run = s2.sample_run(0)
    rom2 = mm.ReducedModel(s2.generator, mm.PolynomialMoment().fit(run.data), mm.design_delta(s2.generator))
    t2, u2 = log(s2.generator)
    xi0 = s2.generator.omega0
    base2, _ = median_seconds(lambda: rom2.simulate(t2, lambda tau: np.interp([tau], t2, u2), xi0), args.repeats)
    grid2, out2 = median_seconds(lambda: rom2.simulate(t2, u2, xi0), args.repeats)
    print(f"\nS2's generator (nonlinear), the same kind of log: linear hold on the grid {1e3 * grid2:.1f} ms, "
          f"{grid2 / base2:.2f} x the same hold as a callable to LSODA ({1e3 * base2:.1f} ms); error "
          f"{error(out2.xi, reference(rom2, t2, u2, xi0)):.2e}")


if __name__ == "__main__":
    main()
