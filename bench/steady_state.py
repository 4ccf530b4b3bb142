"""The data checks of a Dataset and a fit: the steady-state test's false alarms and misses, and their cost.

    python bench/steady_state.py [--runs 51] [--repeats 5]

1. The steady-state test (momentmatch.steady_state) on the benchmarks' own data,
   the Monte Carlo runs of the `paper` preset (seed 0): every warning there is a
   false alarm. s1-periodic's data window covers less than one pass of the orbit,
   so the test cannot tell there ("unknown").
2. On S2 with its window moved to [25, 75] s, where the transient of x0 ~ N(0, 2 I)
   has not quite decayed: every "steady" is a miss. M2's Fit (17) on the printed
   test window shows what a miss costs.
3. On a transient plant: the pendulum x1' = x2, x2' = -sin(x1) - 0.4 x2 + u,
   y = x1 + 0.2 x1^3, driven at 0.9 rad/s with amplitude 0.5 from rest, for the
   windows [0, 21] and [10, 31] (a transient: every "steady" is a miss) and
   [60, 81] (steady: every warning is a false alarm), at three noise levels.
4. Two experiments of a Duffing oscillator at 0.7 rad/s: a steady one at amplitude
   1, and one at amplitude 1.5 recorded from t = 0 for 0.9 of a period, through
   states no other pass visits: the second cannot be judged ("unknown").
5. With --suite, the suite's benchmarks (docs/suite.md), runs 0 to 20 of the suite
   preset: on each one's own window (steady: a warning is a false alarm), and on
   windows of the same length from t = 0 and from one time constant of its slowest
   mode (a transient: a "steady" is a miss, though a transient below the noise
   does no harm).
6. The cost of the trajectory check of omega (Dataset with a generator) and of the
   steady-state test against an M2 fit at N = 1500 on s2, and of the coverage's
   data region at N = 1500 and 10^5; medians of --repeats.
"""

from __future__ import annotations

import argparse
import dataclasses
import time
import warnings
from collections import Counter

import numpy as np

import momentmatch as mm
from momentmatch.estimators.coverage import data_region
from momentmatch.steady_state import steady_state
from momentmatch.study.runner import run_seed
from momentmatch.trajectory_check import TRAJECTORY_RTOL, check_trajectory

FREQUENCY = 0.9
PENDULUM = mm.NonlinearSystem(lambda x, u: np.array([x[1], -np.sin(x[0]) - 0.4 * x[1] + u[0]]),
                              lambda x, u: np.array([x[0] + 0.2 * x[0] ** 3]), 2)
DRIVE = mm.SignalGenerator(lambda w: np.array([FREQUENCY * w[1], -FREQUENCY * w[0]]), lambda w: w[:1],
                           np.array([0.0, 0.5]))
DUFFING = mm.NonlinearSystem(lambda x, u: np.array([x[1], -0.3 * x[1] - x[0] - x[0] ** 3 + u[0]]),
                             lambda x, u: x[:1], 2)


def _tone(amplitude: float) -> mm.SignalGenerator:
    return mm.SignalGenerator(lambda w: np.array([0.7 * w[1], -0.7 * w[0]]), lambda w: w[:1], [amplitude, 0.0])


def _verdict(data: mm.Dataset):
    return steady_state(data.t, data.omega, data.z, data.experiment)


def _row(label: str, verdicts: list, note: str = "") -> None:
    counts = Counter(v.verdict for v in verdicts)
    ratios = np.array([v.noise_ratio for v in verdicts if np.isfinite(v.noise_ratio)])
    spread = f"{np.min(ratios):.3g} / {np.median(ratios):.3g} / {np.max(ratios):.3g}" if ratios.size else "-"
    print(f"| {label} | {len(verdicts)} | {counts['transient']} | {counts['steady']} | {counts['unknown']} | "
          f"{spread} | {note} |", flush=True)


def _median_seconds(call, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        call()
        times.append(time.perf_counter() - start)
    return float(np.median(times))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=51)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--suite", action="store_true", help="only the suite's benchmarks, 21 runs each")
    args = parser.parse_args()
    mm.runtime.configure(blas_threads=1)
    print("| data | fits | transient (warned) | steady | unknown | noise ratio min / median / max | note |")
    print("| --- | ---: | ---: | ---: | ---: | --- | --- |")
    if args.suite:
        _suite()
        return
    for name in ("s2", "s1-periodic"):
        bench = mm.benchmarks.get(name)
        verdicts = [_verdict(bench.sample_run(run_seed(0, name, run)).data) for run in range(args.runs)]
        _row(f"{name}, runs 0-{args.runs - 1} of the paper preset", verdicts)
    early = dataclasses.replace(mm.benchmarks.get("s2"), data_window=(25.0, 75.0))
    verdicts, fits = [], []
    for run in range(args.runs):
        sample = early.sample_run(run_seed(0, "s2", run))
        verdicts.append(_verdict(sample.data))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", mm.MomentMatchWarning)
            y_hat = mm.KernelMoment().fit(sample.data).predict(sample.test.omega, check_extrapolation=False)
        fits.append(mm.fit_index(sample.test.y, y_hat))
    fits = np.array(fits)
    missed = np.array([v.verdict != "transient" for v in verdicts])
    note = (f"M2's Fit: warned {np.min(fits[~missed]):.3f} to {np.max(fits[~missed]):.3f}, missed "
            f"{np.min(fits[missed]):.3f} to {np.max(fits[missed]):.3f}" if missed.any() and (~missed).any() else "")
    _row(f"s2, window [25, 75], runs 0-{args.runs - 1}", verdicts, note)
    for window in ((0.0, 21.0), (10.0, 31.0), (60.0, 81.0)):
        for variance in (0.0, 1e-4, 1e-2):
            seeds = [0] if variance == 0 else range(10)
            verdicts = [_verdict(mm.collect_data(PENDULUM, DRIVE, window=window, n_samples=1500,
                                                 noise_variance=variance, rng=seed)) for seed in seeds]
            _row(f"pendulum [{window[0]:g}, {window[1]:g}], noise variance {variance:g}", verdicts)
    period = 2.0 * np.pi / 0.7
    verdicts = []
    for seed in range(10):
        steady = mm.collect_data(DUFFING, _tone(1.0), (60.0, 60.0 + 3 * period), 900, noise_variance=1e-6, rng=seed)
        first = mm.collect_data(DUFFING, _tone(1.5), (0.0, 0.9 * period), 300, noise_variance=1e-6, rng=seed + 100)
        verdicts.append(_verdict(mm.Dataset.concatenate([steady, first])))
    per = Counter(tuple(e.verdict for e in v.experiments) for v in verdicts)
    _row("Duffing, steady at amplitude 1 + transient at 1.5 from t = 0", verdicts,
         ", ".join(f"{n} x {' + '.join(k)}" for k, n in per.items()))

    bench = mm.benchmarks.get("s2")
    data, _, _ = bench.sample_run(run_seed(0, "s2", 0))
    check = _median_seconds(lambda: check_trajectory(bench.generator, data.t, data.omega, data.experiment,
                                                     TRAJECTORY_RTOL), args.repeats)
    test = _median_seconds(lambda: _verdict(data), args.repeats)
    fit = _median_seconds(lambda: mm.KernelMoment().fit(data), args.repeats)
    print(f"\ns2, N = {data.n_samples} (medians of {args.repeats}): trajectory check of omega {1e3 * check:.1f} ms, "
          f"steady-state test {1e3 * test:.1f} ms, M2 fit {fit:.2f} s; the two checks are "
          f"{100 * (check + test) / fit:.1f}% of the fit")
    for n in (1500, 100_000):
        t = np.linspace(0.0, 500.0, n)
        q = np.column_stack((np.cos(t), np.sin(t)))
        region = _median_seconds(lambda: data_region(q), args.repeats)
        polynomial = _median_seconds(lambda: mm.PolynomialMoment().fit(q, q[:, 0] + q[:, 0] ** 3), args.repeats)
        print(f"coverage data region, N = {n}: {1e3 * region:.1f} ms; an M1 fit (which includes it) "
              f"{1e3 * polynomial:.1f} ms", flush=True)


#: The slowest time constant of each suite benchmark's linearization, in s (their docstrings).
SUITE_TIME_CONSTANTS = {"rl-ladder-100": 5.0, "rl-ladder-1000": 5.0, "rl-ladder-vdp": 5.0, "toda-100": 399.1,
                        "duffing-two-tone": 6.67, "ladder-five-tone": 5.0}


def _suite(runs: int = 21) -> None:
    from momentmatch.benchmarks import SUITE

    for name in SUITE:
        bench = mm.benchmarks.get(name)
        t0, t1 = bench.data_window
        tau = SUITE_TIME_CONSTANTS[name]
        for start in (t0, 0.0, tau):
            moved = dataclasses.replace(bench, data_window=(start, start + t1 - t0))
            verdicts = [_verdict(moved.sample_run(run_seed(0, name, run)).data) for run in range(runs)]
            kind = "its window" if start == t0 else "transient window"
            _row(f"{name}, {kind} [{start:g}, {start + t1 - t0:g}]", verdicts,
                 "; ".join(sorted({v.reason for v in verdicts if v.verdict == "unknown"}))[:160])


if __name__ == "__main__":
    main()
