"""The data checks of a Dataset and a fit: the steady-state test's false alarms and misses, and the cost.

    python bench/steady_state.py [--runs 51] [--repeats 5]

1. The steady-state test (momentmatch.steady_state) on the benchmarks' own data,
   the Monte Carlo runs of the `paper` preset (seed 0): every warning there is a
   false alarm. s1-periodic's data window covers less than one pass of the orbit,
   so the test cannot tell there ("unknown"), which is no warning.
2. On a transient plant: the pendulum x1' = x2, x2' = -sin(x1) - 0.4 x2 + u,
   y = x1 + 0.2 x1^3, driven at 0.9 rad/s with amplitude 0.5 from rest, for the
   windows [0, 21] and [10, 31] (a transient: every "steady" is a miss) and
   [60, 81] (steady: every warning is a false alarm), at three noise levels.
3. The cost of the trajectory check of omega (Dataset with a generator) against
   an M2 fit at N = 1500 on s2, medians of --repeats.
"""

from __future__ import annotations

import argparse
import time
from collections import Counter

import numpy as np

import momentmatch as mm
from momentmatch.trajectory_check import TRAJECTORY_RTOL, check_trajectory
from momentmatch.steady_state import steady_state
from momentmatch.study.runner import run_seed

FREQUENCY = 0.9
PENDULUM = mm.NonlinearSystem(lambda x, u: np.array([x[1], -np.sin(x[0]) - 0.4 * x[1] + u[0]]),
                              lambda x, u: np.array([x[0] + 0.2 * x[0] ** 3]), 2)
DRIVE = mm.SignalGenerator(lambda w: np.array([FREQUENCY * w[1], -FREQUENCY * w[0]]), lambda w: w[:1],
                           np.array([0.0, 0.5]))


def _row(label: str, verdicts: list) -> None:
    counts = Counter(v.verdict for v in verdicts)
    ratios = np.array([v.noise_ratio for v in verdicts if np.isfinite(v.noise_ratio)])
    spread = f"{np.min(ratios):.3g} / {np.median(ratios):.3g} / {np.max(ratios):.3g}" if ratios.size else "-"
    print(f"| {label} | {len(verdicts)} | {counts['transient']} | {counts['steady']} | {counts['unknown']} | {spread} |")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=51)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    print("| data | fits | transient (warned) | steady | unknown | noise ratio min / median / max |")
    print("| --- | ---: | ---: | ---: | ---: | --- |")
    for name in ("s2", "s1-periodic"):
        bench = mm.benchmarks.get(name)
        verdicts = []
        for run in range(args.runs):
            data, _, _ = bench.sample_run(run_seed(0, name, run))
            verdicts.append(steady_state(data.t, data.omega, data.z, data.experiment))
        _row(f"{name}, runs 0-{args.runs - 1} of the paper preset", verdicts)
    for window in ((0.0, 21.0), (10.0, 31.0), (60.0, 81.0)):
        for variance in (0.0, 1e-4, 1e-2):
            seeds = [0] if variance == 0 else range(10)
            verdicts = []
            for seed in seeds:
                data = mm.collect_data(PENDULUM, DRIVE, window=window, n_samples=1500, noise_variance=variance,
                                       rng=seed)
                verdicts.append(steady_state(data.t, data.omega, data.z, data.experiment))
            _row(f"pendulum [{window[0]:g}, {window[1]:g}], noise variance {variance:g}", verdicts)

    bench = mm.benchmarks.get("s2")
    data, _, _ = bench.sample_run(run_seed(0, "s2", 0))
    checks, fits = [], []
    for _ in range(args.repeats):
        start = time.perf_counter()
        check_trajectory(bench.generator, data.t, data.omega, data.experiment, TRAJECTORY_RTOL)
        checks.append(time.perf_counter() - start)
        start = time.perf_counter()
        mm.KernelMoment().fit(data)
        fits.append(time.perf_counter() - start)
    check, fit = float(np.median(checks)), float(np.median(fits))
    print(f"\ntrajectory check of omega, s2, N = {data.n_samples}: {1e3 * check:.1f} ms (median of {args.repeats}); "
          f"M2 fit {fit:.2f} s; the check is {100 * check / fit:.1f}% of the fit")


if __name__ == "__main__":
    main()
