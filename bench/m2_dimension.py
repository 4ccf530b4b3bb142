"""M2 as the generator's dimension grows: where the fit's time goes, and what skipping narrow sigmas changes.

    python bench/m2_dimension.py [--runs 5] [--n-compare 1000] [--repeats 3]

1. ``KernelMoment()`` with its defaults (10 folds x 5 repeats) on duffing-two-tone
   (4-D generator state) and ladder-five-tone (10-D) at N = 3000: the median fit
   time of --repeats, with the factor's rank per sigma and the sigmas skipped
   (``cv_results_["skipped"]``), and the cost of one sigma's CV at the rank it
   would have (the baseline: every sigma scored, as before).
2. On 5 runs per suite benchmark at N <= 1500 (--n-compare for the two
   high-dimensional ones): the Fit with the defaults against the Fit with every
   sigma scored (``SCREEN_RANK`` above N, the exact path), and |change|.
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import time
import warnings

import numpy as np

import momentmatch as mm
from momentmatch.benchmarks import SUITE
from momentmatch.estimators import kernel
from momentmatch.study.runner import run_seed


def _fit(data: mm.Dataset, **kwargs) -> tuple[mm.KernelMoment, float]:
    start = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", mm.MomentMatchWarning)
        est = mm.KernelMoment(**kwargs).fit(data)
    return est, time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=5)
    parser.add_argument("--n-compare", type=int, default=1000)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--skip-timing", action="store_true", help="only part 2")
    parser.add_argument("--timing-only", action="store_true", help="only part 1")
    args = parser.parse_args()
    mm.runtime.configure(blas_threads=1)
    if not args.skip_timing:
        for name in ("duffing-two-tone", "ladder-five-tone"):
            bench = dataclasses.replace(mm.benchmarks.get(name), n_samples=3000)
            data = bench.sample_run(run_seed(0, name, 0)).data
            times = []
            for _ in range(args.repeats):
                est, seconds = _fit(data)
                times.append(seconds)
            cv = est.cv_results_
            print(f"{name}, N = 3000, d_q = {data.q.shape[1]}: median {statistics.median(times):.1f} s "
                  f"({', '.join(f'{t:.1f}' for t in times)}); sigma_ {est.sigma_:.3g}, gamma_ {est.gamma_:.3g}")
            print(f"  sigmas {np.round(cv['sigma'], 3).tolist()}\n  ranks  {cv['rank'].tolist()}\n"
                  f"  skipped {int(cv['skipped'].sum())} of {cv['sigma'].size}", flush=True)
    if args.timing_only:
        return
    print("\n| benchmark | N | d_q | runs | sigmas skipped (per run) | max abs change of Fit | "
          "time, defaults / every sigma (median s) |")
    print("| --- | ---: | ---: | ---: | --- | ---: | --- |")
    for name in SUITE:
        bench = mm.benchmarks.get(name)
        n = min(bench.n_samples, args.n_compare if bench.generator.d_omega > 2 else 1500)
        bench = dataclasses.replace(bench, n_samples=n)
        changes, skipped, fast, slow = [], [], [], []
        for run in range(args.runs):
            sample = bench.sample_run(run_seed(0, name, run))
            screened, t_fast = _fit(sample.data, solver="exact")
            skipped.append(int(screened.cv_results_["skipped"].sum()))
            if skipped[-1]:
                saved, kernel.SCREEN_RANK = kernel.SCREEN_RANK, n + 1
                try:
                    full, t_slow = _fit(sample.data, solver="exact")
                finally:
                    kernel.SCREEN_RANK = saved
            else:  # nothing skipped: the same computation
                full, t_slow = screened, t_fast
            fits = [mm.fit_index(sample.test.y, e.predict(sample.test.omega, check_extrapolation=False))
                    for e in (screened, full)]
            changes.append(abs(fits[0] - fits[1]))
            fast.append(t_fast)
            slow.append(t_slow)
        print(f"| {name} | {n} | {bench.generator.d_omega} | {args.runs} | {skipped} | {max(changes):.2e} | "
              f"{statistics.median(fast):.1f} / {statistics.median(slow):.1f} |", flush=True)


if __name__ == "__main__":
    main()
